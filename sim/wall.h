// Wall: a 2-d agent in two rooms joined by a door in the dividing wall; the door's height varies per
// episode and goals lie in the room the agent is not in.
//
// Units: the frame shows [-3.25, 3.25]^2 (1 unit = 10 px of the reference's 65 px frame); rooms are
// x in [-3, -0.15] and [0.15, 3]; the door is 1.2 wide, centred at y = door in [-1.8, 1.8].
// The agent (radius 0.2) follows a velocity command through stiff velocity actuators, close to the
// reference's kinematic pos += 2 px * action per step.
//   action  (2): velocity in x, y, in [-1, 1] (x 4 units/s; 0.2 units = 2 px per 0.05 s step)
//   state   (5): x, y, vx, vy, door
//   proprio (2): x, y
//   success: |xy - goal xy| < 0.45 (the reference's 4.5 px of 65); distance: |xy - goal xy|
#ifndef SPARSEPLAN_SIM_WALL_H_
#define SPARSEPLAN_SIM_WALL_H_

#include <memory>
#include <vector>

#include "sim/mujoco_env.h"

namespace sparseplan::sim {

class Wall : public MujocoEnv {
 public:
  static constexpr double kSuccessRadius = 0.45;
  static constexpr double kDoorHalfWidth = 0.6;
  static constexpr double kMaxDoor = 1.8;  // |door centre| limit
  static constexpr double kMaxSpeed = 4.0;

  static absl::StatusOr<std::unique_ptr<Wall>> Create(const EnvOptions& options);

  int state_dim() const override { return 5; }
  int proprio_dim() const override { return 2; }
  std::vector<double> State() const override;
  absl::Status SetState(std::span<const double> state) override;
  std::vector<double> Proprio() const override;
  std::vector<double> SampleGoalState(uint64_t seed) const override;
  bool IsSuccess(std::span<const double> goal) const override;
  double DistanceToGoal(std::span<const double> goal) const override;

  double door() const { return door_; }

 private:
  Wall(const EnvOptions& options, ModelPtr model, DataPtr data, int upper, int lower);

  absl::Status ResetEpisode(SimRandom& rng) override;
  absl::Status Advance(std::span<const double> action) override;
  void PlaceDoor(double door);

  int upper_mocap_;  // mocap index of the divider segment above the door
  int lower_mocap_;
  double door_ = 0;
};

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_WALL_H_
