// SimRobot: a MuJoCo env (sim/) as the robot of the async loop: Capture returns the env's latest
// observation, Apply steps the physics with the action. Optionally keeps every frame for a video.
#ifndef SPARSEPLAN_CLIENT_SIM_ROBOT_H_
#define SPARSEPLAN_CLIENT_SIM_ROBOT_H_

#include <cstdint>
#include <vector>

#include "client/robot_io.h"
#include "sim/env.h"

namespace sparseplan::client {

// Used by one thread; borrows `env`, which must have been Reset (`initial` is what Reset returned).
class SimRobot final : public RobotIo {
 public:
  SimRobot(sim::Env& env, sim::Observation initial, bool keep_frames);

  absl::StatusOr<RobotFrame> Capture() override;
  // Steps the env once (actions outside the bounds are clipped by the env).
  absl::Status Apply(std::span<const float> action) override;

  // The frames seen, the initial one first (only with keep_frames).
  const std::vector<std::vector<uint8_t>>& frames() const { return frames_; }

 private:
  sim::Env& env_;
  sim::Observation last_;
  bool keep_frames_;
  std::vector<std::vector<uint8_t>> frames_;
  std::vector<double> action_;
};

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_SIM_ROBOT_H_
