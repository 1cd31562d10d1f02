// AsyncRobotOptions: the knobs of the async robot loop (AsyncRobot, client/async_robot.h), each with its
// meaning and default beside it, and the check RunEpisode applies to them.
#ifndef SPARSEPLAN_CLIENT_ASYNC_ROBOT_OPTIONS_H_
#define SPARSEPLAN_CLIENT_ASYNC_ROBOT_OPTIONS_H_

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "client/action_queue.h"
#include "client/image_codec.h"

namespace sparseplan::client {

struct AsyncRobotOptions {
  int action_dim = 2;                                      // raw action size
  double chunk_size_threshold = 0.5;                       // g: send when queue / chunk size <= g; in [0, 1]
  AggregateFn aggregate = AggregateFn::kWeightedAverage;   // merges overlapping steps
  absl::Duration control_period = absl::Milliseconds(50);  // one action per period (20 Hz)
  // Actions per chunk for the threshold (and OpenSession.chunk_size); 0: the length of the chunks the
  // server returns (H * frameskip).
  int chunk_size = 0;
  std::vector<float> safe_action;  // held on an underrun; empty: zeros
  // Each observation carries a latency budget: how long the queue lasts after it (queued actions x
  // control period; for an empty queue, threshold x chunk; before the first chunk, reply_timeout) times this
  // fraction, the rest being left for transport and jitter. The server fits drop ratio and CEM iterations
  // into it, so a plan arrives before the queue runs dry. 0: no budget (the session's drop ratio or budget
  // decides).
  double latency_budget_fraction = 0.7;
  // Real-time chunking: each observation (without proposals) carries the queued actions the robot will
  // execute before the reply can arrive (those within the latency budget; the whole queue without a
  // budget, at most chunk size - 1), and the server plans what follows them, so the reply continues from
  // where the robot will be instead of from where it was observed.
  bool queued_actions = true;
  ImageEncoding image_encoding = ImageEncoding::kPng;
  // Send observations only frameskip steps (or multiples) after the previous one, so the server's history
  // window (frames frameskip apart) stays complete; must-go observations ignore it. Off by default: the
  // threshold alone decides, as in LeRobot.
  bool align_to_frameskip = false;
  int proposal_chunk_length = 0;               // rows per proposed candidate (H * frameskip); 0: 25
  std::vector<float> action_low, action_high;  // proposals are clipped to these (empty: not clipped)

  absl::Duration reply_timeout = absl::Seconds(10);  // an observation (or open) unanswered this long
                                                     // breaks the stream
  absl::Duration reconnect_initial_backoff = absl::Milliseconds(100);
  absl::Duration reconnect_max_backoff = absl::Seconds(1);
  absl::Duration reconnect_timeout = absl::Seconds(30);  // disconnected this long: the episode fails
  uint64_t seed = 0;                                     // backoff jitter
  // Arrival: once a chunk's observed_cost (the model's cost between the observed frame and the goal) is
  // below this, the robot has arrived: it sends no more observations and holds the safe action for the
  // rest of the episode. < 0: the threshold the server reports for its model (SessionOpened.stop_cost;
  // 0 there means none); 0: never stop.
  double stop_cost = -1;
};

// OK when every field is in range; otherwise InvalidArgument naming the field (or fields) and what is
// wrong. Pure: thread-safe.
absl::Status ValidateAsyncRobotOptions(const AsyncRobotOptions& options);

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_ASYNC_ROBOT_OPTIONS_H_
