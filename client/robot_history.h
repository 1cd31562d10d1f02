// RobotHistory: what the async robot remembers of one episode for the planner, by timestep (timestep t =
// actions executed before it): the recent frames with their capture times on the robot's clock, and the
// action executed at each step. From them it builds the messages that carry history: the observation of a
// stored frame, the actions executed between two observations, and OpenSession.history when a broken
// session is re-opened.
//
// Not thread-safe: owned by one AsyncRobot and used on its thread. The owner decides what to keep (Prune).
#ifndef SPARSEPLAN_CLIENT_ROBOT_HISTORY_H_
#define SPARSEPLAN_CLIENT_ROBOT_HISTORY_H_

#include <cstdint>
#include <map>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "client/image_codec.h"
#include "client/robot_io.h"
#include "sparseplan/v1/planner.pb.h"

namespace sparseplan::client {

class RobotHistory {
 public:
  // A captured frame and when it was captured (the robot's clock).
  struct StoredFrame {
    RobotFrame frame;
    absl::Duration captured;
  };

  // `action_dim`: the size of every executed action; `encoding`: how observations carry their image.
  RobotHistory(int action_dim, ImageEncoding encoding) : action_dim_(action_dim), encoding_(encoding) {}

  // Forgets every frame and action (a new episode).
  void Clear();
  // Stores the frame captured at timestep t, replacing one stored there.
  void AddFrame(int64_t t, RobotFrame frame, absl::Duration captured);
  // Stores the action executed at timestep t (action_dim values).
  void AddExecuted(int64_t t, std::vector<float> action);

  bool empty() const { return frames_.empty(); }  // no frame stored
  // The newest stored frame and its timestep. REQUIRES: !empty().
  int64_t latest_timestep() const { return frames_.rbegin()->first; }
  const RobotFrame& latest_frame() const { return frames_.rbegin()->second.frame; }
  // The frame stored at t. REQUIRES: stored and not pruned (std::out_of_range otherwise).
  const StoredFrame& frame(int64_t t) const { return frames_.at(t); }

  // The observation of the frame at t: its image in the encoding, proprio, timestep t and capture time (in
  // microseconds on the robot's clock, informational). REQUIRES: a frame at t. Errors: the encoder's.
  absl::StatusOr<v1::Observation> MakeObservation(int64_t t) const;
  // Sets `out` to the actions executed at timesteps [from, to) as a (to - from, action_dim) array.
  // REQUIRES: `out` empty, from < to, and every one of those actions stored (std::out_of_range otherwise).
  void ExecutedActions(int64_t from, int64_t to, v1::FloatArray* out) const;
  // OpenSession.history for a re-opened session: the last num_hist frames ending at `end`, frameskip apart,
  // with the actions executed between the first and `end`. It reaches back only while the earlier frame
  // and every action from it to the next are still stored, so it may hold fewer frames (at least `end`'s).
  // REQUIRES: a frame at end; num_hist, frameskip >= 1. Errors: the encoder's.
  absl::StatusOr<v1::History> ResumeHistory(int64_t end, int num_hist, int frameskip) const;

  // Forgets the frames before timestep `frames_from` and the actions before `actions_from`.
  void Prune(int64_t frames_from, int64_t actions_from);

 private:
  int action_dim_;
  ImageEncoding encoding_;
  std::map<int64_t, StoredFrame> frames_;           // by timestep: the recent ones (observations, resumption)
  std::map<int64_t, std::vector<float>> executed_;  // by timestep: actions the server may still need
};

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_ROBOT_HISTORY_H_
