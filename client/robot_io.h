// RobotIo: the robot's sensors and actuators as the control loop sees them (a MuJoCo env in
// sparseplan-robot, a fake in tests, real hardware elsewhere).
#ifndef SPARSEPLAN_CLIENT_ROBOT_IO_H_
#define SPARSEPLAN_CLIENT_ROBOT_IO_H_

#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/statusor.h"

namespace sparseplan::client {

// What the robot senses at one control timestep, before that timestep's action.
struct RobotFrame {
  std::vector<uint8_t> rgb;  // (height, width, 3), top row first
  int width = 0;
  int height = 0;
  std::vector<float> proprio;  // raw proprioception
};

// Used by one thread (the control loop).
class RobotIo {
 public:
  virtual ~RobotIo() = default;
  // The current camera frame and proprioception.
  virtual absl::StatusOr<RobotFrame> Capture() = 0;
  // Executes one raw action; it holds until the next Apply. An error ends the episode.
  virtual absl::Status Apply(std::span<const float> action) = 0;
};

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_ROBOT_IO_H_
