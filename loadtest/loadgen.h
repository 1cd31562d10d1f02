// The load generator (sparseplan-loadgen, whose main parses flags and calls RunLoadgen): drives a planning
// server with many synthetic robots (loadtest/synthetic_robot.h) and reports latency percentiles
// (p50 / p90 / p99 / p99.9 of OK calls, from a high-resolution histogram: loadtest/latency_histogram.h),
// throughput and errors by code.
//
// Closed loop (default): each of options.robots robots sends its next request as soon as the previous one
// answered (a robot replanning as fast as it can). Open loop (rate R): requests arrive as a Poisson process
// of R per second regardless of answers, so slow answers cannot hide queueing (no coordinated omission);
// latency is measured from each request's scheduled arrival time. period_ms P paces the closed loop like
// robots at a control rate: each robot sends at most one request per P ms (the next one at once when an
// answer took longer than P), so the load leaves the server the headroom a deployment has.
//
// Mode stream: each robot holds one Planner.Stream session (the SmolVLA-style async pattern): it opens the
// session with its goal, then sends an observation (with the frameskip actions executed since the previous
// one and K candidate chunks to rank) and waits for the answer before sending the next. After num_hist
// observations the server's session ring holds a full history window.
#ifndef SPARSEPLAN_LOADTEST_LOADGEN_H_
#define SPARSEPLAN_LOADTEST_LOADGEN_H_

#include <grpcpp/grpcpp.h>

#include <memory>
#include <ostream>

#include "absl/status/statusor.h"
#include "loadtest/loadgen_options.h"
#include "loadtest/synthetic_robot.h"
#include "nlohmann/json.hpp"

namespace sparseplan::loadtest {

// A connected server and the shape of the model the load asks for.
struct LoadTarget {
  std::shared_ptr<grpc::Channel> channel;
  ModelShape shape;
};

// Connects to options.target (TLS when options.tls_ca is set), waiting up to 10 s, and describes
// options.model. Unavailable "cannot connect to <target>" when it does not connect; the Describe call's code
// with "Models.Describe: <message>" when that fails.
absl::StatusOr<LoadTarget> ConnectLoadTarget(const LoadgenOptions& options);

// One measured run at options.rate (0: closed loop) with options.robots robots, each on its own thread:
// the summary JSON (target, mode, robots, seconds, requests, ok, throughput_rps, latency_ms {p50, p90,
// p99, p999} of OK calls, the server's p50 timings, batched_with_p50, codes {code: count}). Blocks for
// warmup_s + duration_s and the answers then outstanding. Requests that fail count under their code.
nlohmann::json RunLoad(const LoadgenOptions& options, const LoadTarget& target);

// The whole tool, for options that passed ValidateLoadgenOptions: connects, then either one run (a summary
// line on `out`, or with options.json the summary JSON) or, with sweep_rates, one open-loop run per rate
// (a progress line each on `err`, then the JSON array of summaries on `out`, then the plot). Errors: those
// of ConnectLoadTarget; Internal "--plot: cannot write <path>".
absl::Status RunLoadgen(const LoadgenOptions& options, std::ostream& out, std::ostream& err);

}  // namespace sparseplan::loadtest

#endif  // SPARSEPLAN_LOADTEST_LOADGEN_H_
