#include "client/sim_robot.h"

namespace sparseplan::client {

SimRobot::SimRobot(sim::Env& env, sim::Observation initial, bool keep_frames)
    : env_(env), last_(std::move(initial)), keep_frames_(keep_frames), action_(env.action_dim()) {
  if (keep_frames_) frames_.push_back(last_.rgb);
}

absl::StatusOr<RobotFrame> SimRobot::Capture() {
  RobotFrame f;
  f.rgb = last_.rgb;
  f.width = f.height = env_.image_size();
  f.proprio.assign(last_.proprio.begin(), last_.proprio.end());
  return f;
}

absl::Status SimRobot::Apply(std::span<const float> action) {
  if (static_cast<int>(action.size()) != env_.action_dim()) {
    return absl::InvalidArgumentError("action: wrong size for the env");
  }
  for (size_t i = 0; i < action.size(); ++i) action_[i] = action[i];
  absl::StatusOr<sim::Observation> obs = env_.Step(action_);
  if (!obs.ok()) return obs.status();
  last_ = std::move(*obs);
  if (keep_frames_) frames_.push_back(last_.rgb);
  return absl::OkStatus();
}

}  // namespace sparseplan::client
