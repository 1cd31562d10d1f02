// Wall: a 2-d agent in two rooms joined by a door in the dividing wall; goals lie in the room the agent
// is not in.
//
// Units: the frame shows [-3.25, 3.25]^2 (1 unit = 10 px of the reference's 65 px frame); rooms are
// x in [-3, -0.15] and [0.15, 3]; the door is 1.2 wide, centred at y = door.
// The agent (radius 0.2) follows a velocity command through stiff velocity actuators, close to the
// reference's kinematic pos += 2 px * action per step.
// Layouts (EnvOptions::variant):
//   "" or "reference" (default): the reference evaluation's layout: the door in the middle (y = 0) in
//       every episode, and 4 px per step and axis (8 units/s), the reach of the reference's unclipped
//       pos += 2 px * action;
//   "random-door" (the layout before 2026-12-22): the door's centre is drawn per episode in [-1.8, 1.8],
//       and an action of 1 moves the agent 2 px per step and axis (4 units/s).
//   action  (2): velocity in x, y, in [-1, 1] (x max_speed() units/s per 0.05 s step)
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

  // options.variant: "", "reference" or "random-door". Errors: unknown variant, missing or invalid asset.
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
  // Units per second of an action of 1 (4 or 8, by layout).
  double max_speed() const { return max_speed_; }
  // Whether every episode has the door in the middle (the default "reference" layout).
  bool fixed_door() const { return fixed_door_; }

 private:
  Wall(const EnvOptions& options, ModelPtr model, DataPtr data, int upper, int lower, double max_speed,
       bool fixed_door);

  absl::Status ResetEpisode(Rng& rng) override;
  absl::Status Advance(std::span<const double> action) override;
  void PlaceDoor(double door);

  int upper_mocap_;  // mocap index of the divider segment above the door
  int lower_mocap_;
  double max_speed_;
  bool fixed_door_;
  double door_ = 0;
};

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_WALL_H_
