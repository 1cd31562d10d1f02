// PushT: push a T-shaped block to a goal pose with a disc pusher (see sim/pusher_env.h for the pusher,
// the units and the controller). The T is a 1.2 x 0.3 bar over a 0.3 x 0.9 stem; its pose is the
// centre of area and the rotation about it.
//   action  (2): relative position target in [-1, 1]^2 (x 1 unit = 100 px)
//   state  (10): pusher x, y, block x, y, angle, pusher vx, vy, block vx, vy, angular velocity
//   proprio (4): pusher x, y, vx, vy
//   success: |(pusher xy, block xy) - goal| < 0.2 (the reference's 20 px) and |angle - goal| < pi/9
//   distance: |(pusher xy, block xy) - goal| + kAngleWeight * |angle - goal|  (angle wrapped to [-pi, pi])
#ifndef SPARSEPLAN_SIM_PUSH_T_H_
#define SPARSEPLAN_SIM_PUSH_T_H_

#include <memory>
#include <numbers>
#include <vector>

#include "sim/pusher_env.h"

namespace sparseplan::sim {

// Wraps an angle to [-pi, pi].
double WrapAngle(double a);

class PushT : public PusherEnv {
 public:
  static constexpr double kPositionTolerance = 0.2;
  static constexpr double kAngleTolerance = std::numbers::pi / 9;
  // Makes the two tolerances count alike in the distance (0.2 units ~ pi/9 rad).
  static constexpr double kAngleWeight = kPositionTolerance / kAngleTolerance;

  static absl::StatusOr<std::unique_ptr<PushT>> Create(const EnvOptions& options);

  int state_dim() const override { return 10; }
  std::vector<double> State() const override;
  absl::Status SetState(std::span<const double> state) override;
  // A random block pose on the table, and a pusher position clear of the block.
  std::vector<double> SampleGoalState(uint64_t seed) const override;
  bool IsSuccess(std::span<const double> goal) const override;
  double DistanceToGoal(std::span<const double> goal) const override;

 private:
  PushT(const EnvOptions& options, ModelPtr model, DataPtr data);

  absl::Status ResetEpisode(Rng& rng) override;
  // Block pose and pusher position drawn as the reference does (pusher clear of the block).
  static std::vector<double> RandomLayout(Rng& rng);

  int block_qpos_ = 0;  // block_x; block_y, block_rot follow
  int block_qvel_ = 0;
};

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_PUSH_T_H_
