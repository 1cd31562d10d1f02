// PointMaze: a point mass in a D4RL maze2d layout (U-maze by default, "medium" as a variant).
//
// Units are maze cells (cell (i, j) is centred at x = i, y = j). Physics: timestep 0.01 s, 5 physics steps
// per action, joint damping 1, velocities clipped to [-5, 5] before each action as in D4RL.
//   action  (2): force in x, y, in [-1, 1] (gear 100)
//   state   (4): x, y, vx, vy
//   proprio (4): x, y, vx, vy
//   success: |xy - goal xy| < 0.5; distance: |xy - goal xy| in cells
// Episodes: Reset starts at a free cell's centre (+-0.1) nearly at rest, as D4RL (the datasets). The
// reference evaluation (DINO-WM's random_state) instead draws start and goal positions uniformly over the
// free area at least kFreeMargin from every wall, the start with a velocity uniform in +-kStartSpeed per
// axis: SampleStartState and SampleGoalState draw them so (goals at rest: success ignores velocity).
// Frames: a top-down view of the whole maze (walls blue, floor grey, agent red).
#ifndef SPARSEPLAN_SIM_POINT_MAZE_H_
#define SPARSEPLAN_SIM_POINT_MAZE_H_

#include <memory>
#include <string>
#include <vector>

#include "sim/mujoco_env.h"

namespace sparseplan::sim {

// A maze layout: rows of '#' (wall) and 'O' (free); row index is x, column index is y.
const std::vector<std::string>& PointMazeLayout(const std::string& variant);

class PointMaze : public MujocoEnv {
 public:
  static constexpr double kSuccessRadius = 0.5;
  static constexpr double kFreeMargin = 0.2;        // reference: x in [0.5, 1.1] for a cell at 0.8 +- 0.5
  static constexpr double kStartSpeed = 5.2262554;  // reference: its dataset's velocity range

  // options.variant: "" or "umaze", or "medium". Errors: unknown variant, missing or invalid asset.
  static absl::StatusOr<std::unique_ptr<PointMaze>> Create(const EnvOptions& options);

  int state_dim() const override { return 4; }
  int proprio_dim() const override { return 4; }
  std::vector<double> State() const override;
  absl::Status SetState(std::span<const double> state) override;
  std::vector<double> Proprio() const override { return State(); }
  std::vector<double> SampleGoalState(uint64_t seed) const override;
  std::optional<std::vector<double>> SampleStartState(uint64_t seed) const override;
  bool IsSuccess(std::span<const double> goal) const override;
  double DistanceToGoal(std::span<const double> goal) const override;

  // Centres of the free cells, in layout order (row-major).
  const std::vector<std::pair<double, double>>& free_cells() const { return free_cells_; }

 private:
  PointMaze(const EnvOptions& options, ModelPtr model, DataPtr data,
            std::vector<std::pair<double, double>> free, std::vector<std::string> layout);

  absl::Status ResetEpisode(Rng& rng) override;
  // A position uniform over the free area at least kFreeMargin (per axis) from every wall cell.
  std::pair<double, double> SampleFreePosition(Rng& rng) const;
  bool IsFreePosition(double x, double y) const;
  absl::Status Advance(std::span<const double> action) override;

  std::vector<std::pair<double, double>> free_cells_;
  std::vector<std::string> layout_;
};

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_POINT_MAZE_H_
