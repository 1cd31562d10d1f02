// AsyncRobot: the robot side of a planner session in the SmolVLA / LeRobot async-inference pattern.
//
// Every control period the loop captures the current frame (timestep t = actions executed so far) and
// executes the queued action for t. It sends the frame as an observation when queue size / chunk size
// <= g (chunk_size_threshold) and no observation is outstanding; with an empty queue the observation is
// must-go (sent at once, once per received chunk). A returned chunk is numbered from its observation's
// timestep: rows for timesteps already executed are stale and dropped, rows that overlap queued actions
// are merged with the aggregate function, the rest are queued. With nothing queued the robot holds the
// safe action (an underrun). Each observation carries the actions executed since the previous one.
//
// Resilience: when the stream breaks (or an answer is overdue) the robot keeps executing what it has
// queued, reconnects with exponential backoff and re-opens the session by resending its goal and its
// last num_hist frames, frameskip steps apart, with the actions executed between them; timesteps keep
// counting, so no action is executed twice. Permanent errors (bad request, unauthenticated, unknown
// model) end the episode at once.
//
// Latency is measured on the robot's clock only (capture to answer), alongside the server's own
// timings; the two clocks are never compared.
//
// Clock, transport, robot and proposal source are injected, so tests run the loop on a fake clock.
// The options, with their defaults, are in client/async_robot_options.h; what the robot remembers for
// observations and resumption, in client/robot_history.h.
#ifndef SPARSEPLAN_CLIENT_ASYNC_ROBOT_H_
#define SPARSEPLAN_CLIENT_ASYNC_ROBOT_H_

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "client/action_queue.h"
#include "client/async_robot_options.h"
#include "client/chunk_transport.h"
#include "client/clock.h"
#include "client/proposal_source.h"
#include "client/robot_history.h"
#include "client/robot_io.h"

namespace sparseplan::client {

// One executed action, as reported to the execution callback (for logs).
struct ExecutedAction {
  int64_t timestep = 0;
  std::vector<float> action;
  bool held = false;               // the safe action: an underrun, or holding after arrival
  bool arrived = false;            // held because the robot has arrived (not an underrun)
  int64_t chunk_observation = -1;  // observation timestep of the newest chunk that set it
};

struct EpisodeSpec {
  // Model, goal, settings and session id; the robot fills chunk_size and (on resumption) history.
  v1::OpenSession open;
  int64_t max_steps = 100;                                // actions to execute
  std::function<void(const ExecutedAction&)> on_execute;  // optional, called after each action
  const std::atomic<bool>* stop = nullptr;  // optional: when it becomes true the episode ends early
};

// What happened in one episode. Times in milliseconds.
struct EpisodeReport {
  int64_t steps = 0;      // actions executed
  int64_t underruns = 0;  // steps that held the safe action after the first chunk
  int64_t observations_sent = 0;
  int64_t must_go_sent = 0;
  int64_t chunks_received = 0;
  int64_t actions_added = 0, actions_merged = 0, actions_stale = 0;  // rows of received chunks
  int64_t reconnects = 0;          // sessions re-opened after a broken stream
  int64_t reconnect_attempts = 0;  // opens tried after a broken stream (successful or not)
  int64_t reply_timeouts = 0;
  int64_t proposals_failed = 0;     // observations sent without candidates because proposing failed
  int64_t queued_actions_sent = 0;  // rows of queued actions the observations carried (real-time chunking)
  int64_t tick_overruns = 0;        // control periods that started late
  std::vector<double> latency_ms;   // per chunk: capture of its observation -> its arrival
  // Per chunk: latency_ms minus the server's total_ms: what the robot's side and the network add
  // (encoding, proposals, transport). A difference of two durations, never of two clocks.
  std::vector<double> overhead_ms;
  std::vector<double> server_total_ms;  // per chunk, the server's clock
  std::vector<double> server_queue_ms;
  std::vector<double> server_imagine_ms;
  std::vector<double> drop_ratios;     // per chunk: the drop ratio the server used
  std::vector<int> candidate_indices;  // per chunk: the winning proposal (-1: CEM)
  std::vector<double> observed_costs;  // per chunk: the server's observed cost (-1: not reported)
  int64_t arrived_step = -1;           // steps executed when the robot decided it had arrived (-1: never)
  double stop_cost = 0;                // the arrival threshold used (0: none)
  std::string last_error;              // the last transient stream error, if any
  std::string last_proposal_error;
  std::string session_id;
  double seconds = 0;  // episode duration on the robot's clock
};

// Runs episodes; one at a time, on the calling thread. Borrows everything it is given.
class AsyncRobot {
 public:
  // `proposals` may be null (the server runs CEM). Options are validated by RunEpisode.
  AsyncRobot(const AsyncRobotOptions& options, Clock& clock, ChunkTransport& transport, RobotIo& robot,
             ProposalSource* proposals);

  // Runs one episode of spec.max_steps actions and returns its report. The loop starts executing when
  // the first chunk arrives. Errors: InvalidArgument for bad options (naming the field), the stream's
  // status for permanent errors, DeadlineExceeded when reconnecting failed for reconnect_timeout, and
  // the robot's own errors.
  absl::StatusOr<EpisodeReport> RunEpisode(const EpisodeSpec& spec);

 private:
  enum class StreamState { kOpening, kOpen, kClosed };
  struct Pending {  // the outstanding observation
    int64_t timestep = 0;
    absl::Duration captured, sent;
    bool awaiting_proposals = false;
    uint64_t proposal_id = 0;
    v1::StreamObservation observation;  // while awaiting proposals
  };

  absl::Status HandleEvents(absl::Duration now);
  absl::Status HandleChunk(const TransportEvent& event, absl::Duration now);
  void StreamBroke(const absl::Status& status, absl::Duration now);
  void HandleProposals(absl::Duration now);
  absl::Status MaybeReconnect(absl::Duration now);
  void CheckTimeouts(absl::Duration now);
  absl::Status MaybeSend(int64_t t, absl::Duration now);
  // Real-time chunking: the queued actions from t that the robot executes before the reply (options).
  void AttachQueuedActions(int64_t t, int chunk, v1::StreamObservation* message);
  absl::Status Execute(int64_t t);
  int EffectiveChunkSize() const;
  void Prune(int64_t t);

  AsyncRobotOptions options_;
  Clock& clock_;
  ChunkTransport& transport_;
  RobotIo& robot_;
  ProposalSource* proposals_;

  // Per episode.
  const EpisodeSpec* spec_ = nullptr;
  EpisodeReport report_;
  std::optional<ActionQueue> queue_;
  std::map<int64_t, int64_t> origin_;  // timestep -> observation timestep of the chunk that set it
  RobotHistory history_;               // recent frames and executed actions (observations, resumption)
  StreamState state_ = StreamState::kClosed;
  absl::Duration state_since_;                                    // when the current open began
  absl::Duration disconnected_since_ = absl::InfiniteDuration();  // since the last healthy chunk
  absl::Duration reconnect_at_;
  absl::Duration backoff_;
  std::optional<Pending> pending_;
  uint64_t next_proposal_id_ = 1;
  int64_t last_sent_ = -1;  // the server's last observation timestep in this session (-1: none)
  bool started_ = false;    // a chunk arrived: actions are executed
  bool must_go_armed_ = true;
  int num_hist_ = 3, frameskip_ = 5;  // from SessionOpened
  double stop_cost_ = 0;              // the arrival threshold in force (options or SessionOpened)
  bool arrived_ = false;
  int last_chunk_rows_ = 0;
  std::mt19937_64 rng_;
};

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_ASYNC_ROBOT_H_
