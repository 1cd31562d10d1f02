// The load generator's synthetic robot: the frames, goal and candidate chunks it sends (deterministic
// functions of robot, step and seed) and its calls to the server: one unary Rank or Plan request, or one
// observation of a Planner.Stream session. Each call records its latency sample's server side.
//
// Like real robots, each robot keeps one goal for the whole run and names its session (session_id
// "loadgen-<robot>"), so the server can reuse the goal's encoding; no_session_id sends none.
#ifndef SPARSEPLAN_LOADTEST_SYNTHETIC_ROBOT_H_
#define SPARSEPLAN_LOADTEST_SYNTHETIC_ROBOT_H_

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "loadtest/loadgen_options.h"
#include "sparseplan/v1/planner.grpc.pb.h"

namespace sparseplan::loadtest {

// What the requests must fit: the served model's description (Models.Describe).
struct ModelShape {
  int image_size = 64, frameskip = 5, action_dim = 2, proprio_dim = 4;
  std::vector<float> low, high;  // (action_dim) action bounds
};

// One answered (or failed) call. Times in milliseconds; server_* are the server's own timings.
struct Sample {
  double latency_ms;  // from the call's scheduled time to its answer, on the load generator's clock
  int code;           // gRPC status code
  double server_queue_ms, server_total_ms, server_decode_ms, server_encode_ms, server_imagine_ms;
  int64_t batched_with;  // jobs in the engine call that served it
};

// Robot `robot`'s fixed goal: a synthetic frame and proprio 0.5.
v1::Goal RobotGoal(const ModelShape& m, int robot);

// One robot's Stream session: opened with the robot's goal on construction; Step sends one observation
// and waits for its chunk; Finish ends the stream and gives its gRPC code. Borrows `stub`, `options` and
// `m`, which must outlive it. One thread at a time.
class StreamSession {
 public:
  StreamSession(v1::Planner::Stub& stub, const LoadgenOptions& options, const ModelShape& m, int robot,
                const v1::Goal& goal);

  // Sends observation `step` (with the frameskip actions since the previous one and K candidates drawn
  // from `rng`) and waits for its chunk; fills `s`'s server timings. False when the stream broke (see
  // Finish).
  bool Step(int step, std::mt19937_64& rng, Sample* s);

  // Ends the stream (once; later calls return the same code): the server's status, UNKNOWN for a stream
  // that broke with an OK status.
  int Finish();

 private:
  const LoadgenOptions& o_;
  const ModelShape& m_;
  const int robot_;
  grpc::ClientContext ctx_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::StreamRequest, v1::StreamResponse>> stream_;
  bool ok_ = false;
  int code_ = -1;
};

// One unary request of options.mode (rank: K candidates drawn from `rng`; plan: server-side CEM) for
// robot `robot` at timestep `step`, within options.deadline_ms; fills `s`'s server timings and returns the
// gRPC code. Blocks until answered. Thread-safe for distinct `rng` and `s`.
int UnaryRequest(v1::Planner::Stub& stub, const LoadgenOptions& options, const ModelShape& m, int robot,
                 int step, const v1::Goal& goal, std::mt19937_64& rng, Sample* s);

}  // namespace sparseplan::loadtest

#endif  // SPARSEPLAN_LOADTEST_SYNTHETIC_ROBOT_H_
