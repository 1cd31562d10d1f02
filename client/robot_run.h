// RobotRun: what sparseplan-robot does, as a library its main calls. A simulated robot (a MuJoCo env of
// sim/, behind SimRobot) is driven at a fixed control rate by a planning server through Planner.Stream,
// in the SmolVLA async pattern (AsyncRobot). Runs N episodes with goals from the env's sampler and
// reports per episode: success (judged here from the env after acting; never sent to the planner),
// steps, action latency p50/p99, queue underruns and the drop ratio the server used.
//
// Seeds: episode e resets from MixSeed(seed, 2e), draws its goal from MixSeed(MixSeed(seed, 2e+1), 0) and
// plans with MixSeed(seed, 1000+e) (sim/random.h), so runs with the same seed meet the same episodes.
#ifndef SPARSEPLAN_CLIENT_ROBOT_RUN_H_
#define SPARSEPLAN_CLIENT_ROBOT_RUN_H_

#include <atomic>
#include <cstdint>
#include <optional>
#include <ostream>
#include <string>

#include "client/planner_client.h"

namespace sparseplan::client {

// Every knob of a run; sparseplan-robot's flags map one to one onto these fields.
struct RobotRunOptions {
  // Connection. channel.target may list replicas, comma-separated, in failover order (a broken stream
  // re-opens its session on the next); each gets the other channel options. channel.deadline bounds
  // Models.Describe.
  PlannerClientOptions channel;

  // Robot and episodes.
  std::string env = "pointmaze";  // pointmaze, wall, pusht or blockpush
  std::string variant;            // env layout variant (pointmaze: umaze, medium); empty: the env's default
  std::string assets;             // MJCF folder; empty: the source tree's
  int episodes = 3;               // episodes to run
  int64_t steps = 100;            // actions per episode
  uint64_t seed = 0;              // seed of episode starts, goals, planning and proposals
  double fps = 0;                 // control rate in Hz; 0: the env's own rate (1 / control_dt)
  int size = 0;                   // frame size in pixels; 0: the model's image size
  std::string image_encoding = "png";  // png, jpeg or raw

  // Planning.
  std::string model;                                // model name; empty: the server's "default"
  std::string model_version;                        // empty: the latest loaded
  std::string session_prefix = "sparseplan-robot";  // session ids are <prefix>-<seed>-<episode>
  int horizon = 5;                                  // planned steps H (each frameskip actions)
  int samples = 0, topk = 0, iterations = 0;        // CEM; 0: the server's defaults
  bool warm_start = false;                          // CEM starts from the previous plan, shifted
  std::optional<float> drop_ratio;                  // fixed fraction of patch tokens dropped
  std::optional<double> latency_budget_ms;          // the server picks the drop ratio to fit this
  // Each observation asks for its plan within this fraction of the time its queue lasts (0: off); off when
  // drop_ratio or latency_budget_ms is given, which are the user's choice.
  double budget_fraction = 0.7;
  // Arrived (stop observing, hold still) once a chunk's observed cost is below this; < 0: the server's
  // threshold for its model; 0: never.
  double stop_cost = -1;
  std::string selector;  // token selector name; empty: the server's default (random)

  // The async loop (AsyncRobotOptions).
  double threshold = 0.5;                      // g: observe when queue / chunk size <= g
  std::string aggregate = "weighted_average";  // weighted_average, latest_only, average or conservative
  int chunk_size = 0;                          // actions per chunk; 0: H * frameskip
  bool align = false;                          // observe only frameskip steps after the previous one
  bool no_queued_actions = false;              // real-time chunking off
  double reply_timeout_s = 10;                 // an unanswered observation breaks the stream after this
  double reconnect_timeout_s = 30;             // give up after this long without a chunk

  // Proposals.
  std::string proposals = "none";  // none (server CEM), expert (noisy scripted expert) or grpc (a Proposer)
  int candidates = 8;              // K proposals per observation
  double proposal_noise = 0.1;     // expert action noise std
  PlannerClientOptions proposer;   // the Proposer service (proposals "grpc")

  // Output.
  bool json = false;   // one JSON summary on `out`; progress lines go to `err`
  bool quiet = false;  // no progress lines
  std::string
      action_log;        // when set, a TSV of every executed action: episode, timestep, source, chunk, action
  std::string video;     // when set, each episode as <path>-<episode>.mp4 (or a .png contact sheet)
  int video_size = 256;  // video frame size in pixels
};

// Runs options.episodes episodes, one after another on the calling thread, and blocks until they are
// done or `stop` becomes true (it may be set from another thread or a signal handler; the running
// episode then ends early). Progress lines and the summary go to `out` (to `err` with options.json, whose
// JSON document goes to `out`); errors go to `err` as one line "sparseplan-robot: <message>".
// Returns the process exit status: 0 when every episode ran, 130 when stopped, 2 for an option that cannot
// work (no or a malformed target, an unknown env, aggregate or encoding, an env whose action or proprio
// size differs from the model's, proposals that cannot be set up, an unwritable action log), 1 for every
// other failure (the server, an episode, the video). Options outside their flags' ranges are not checked
// here: the caller validates them.
int RunRobot(const RobotRunOptions& options, const std::atomic<bool>& stop, std::ostream& out,
             std::ostream& err);

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_ROBOT_RUN_H_
