#include "client/robot_history.h"

#include <algorithm>
#include <utility>

namespace sparseplan::client {

void RobotHistory::Clear() {
  frames_.clear();
  executed_.clear();
}

void RobotHistory::AddFrame(int64_t t, RobotFrame frame, absl::Duration captured) {
  frames_[t] = {std::move(frame), captured};
}

void RobotHistory::AddExecuted(int64_t t, std::vector<float> action) { executed_[t] = std::move(action); }

absl::StatusOr<v1::Observation> RobotHistory::MakeObservation(int64_t t) const {
  const StoredFrame& stored = frames_.at(t);
  const RobotFrame& f = stored.frame;
  absl::StatusOr<v1::Image> image = EncodeImage(f.rgb, f.width, f.height, encoding_);
  if (!image.ok()) return image.status();
  v1::Observation obs;
  *obs.mutable_image() = std::move(*image);
  obs.mutable_proprio()->Add(f.proprio.begin(), f.proprio.end());
  obs.set_timestep(t);
  obs.set_capture_time_us(absl::ToInt64Microseconds(stored.captured));
  return obs;
}

void RobotHistory::ExecutedActions(int64_t from, int64_t to, v1::FloatArray* out) const {
  out->add_shape(to - from);
  out->add_shape(action_dim_);
  for (int64_t s = from; s < to; ++s) {
    const std::vector<float>& a = executed_.at(s);
    out->mutable_values()->Add(a.begin(), a.end());
  }
}

absl::StatusOr<v1::History> RobotHistory::ResumeHistory(int64_t end, int num_hist, int frameskip) const {
  std::vector<int64_t> stamps{end};
  while (static_cast<int>(stamps.size()) < num_hist) {
    const int64_t prev = stamps.back() - frameskip;
    if (prev < 0 || !frames_.count(prev)) break;
    bool complete = true;
    for (int64_t s = prev; s < prev + frameskip; ++s) complete = complete && executed_.count(s);
    if (!complete) break;
    stamps.push_back(prev);
  }
  std::reverse(stamps.begin(), stamps.end());
  v1::History history;
  for (int64_t ts : stamps) {
    absl::StatusOr<v1::Observation> obs = MakeObservation(ts);
    if (!obs.ok()) return obs.status();
    *history.add_observations() = std::move(*obs);
  }
  // Present even when empty (a single frame has no actions between frames), as the server has always seen.
  v1::FloatArray* actions = history.mutable_executed_actions();
  if (stamps.size() > 1) ExecutedActions(stamps.front(), end, actions);
  return history;
}

void RobotHistory::Prune(int64_t frames_from, int64_t actions_from) {
  frames_.erase(frames_.begin(), frames_.lower_bound(frames_from));
  executed_.erase(executed_.begin(), executed_.lower_bound(actions_from));
}

}  // namespace sparseplan::client
