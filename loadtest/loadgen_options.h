// LoadgenOptions: every knob of sparseplan-loadgen (loadtest/loadgen.h), one field per flag, and the
// checks of the flags that do not go together.
#ifndef SPARSEPLAN_LOADTEST_LOADGEN_OPTIONS_H_
#define SPARSEPLAN_LOADTEST_LOADGEN_OPTIONS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace sparseplan::loadtest {

struct LoadgenOptions {
  std::string target = "127.0.0.1:50051";      // server host:port, or a gRPC target URI of several
  std::string load_balancing = "round_robin";  // gRPC policy over the target's addresses (or pick_first)
  // rank (K given candidates), plan (server-side CEM) or stream (one Planner.Stream session per robot,
  // ranking K candidates per observation; closed loop only).
  std::string mode = "rank";
  int robots = 16;         // concurrent robots (closed loop) or client threads (open loop)
  double duration_s = 20;  // measured seconds
  double warmup_s = 2;     // unmeasured seconds first
  double rate = 0;         // > 0: open loop, Poisson arrivals per second over all robots; 0: closed loop
  double period_ms = 0;  // > 0: closed loop paced, at most one request per robot per period; 0: back to back
  int candidates = 10;   // K candidates per Rank (or per Stream observation)
  int horizon = 5;       // H planned steps
  float drop_ratio = 0.5f;                                    // token drop ratio sent with every request
  int cem_samples = 100, cem_topk = 10, cem_iterations = 10;  // CEM (plan mode)
  double deadline_ms = 60000;                                 // per-request deadline (unary calls)
  std::string api_key;                                        // x-api-key to send; empty: none
  std::string tls_ca;          // PEM CA file: connect with TLS; empty: plaintext
  std::string model;           // model name; empty: the server's default
  bool json = false;           // print one JSON object instead of a line
  bool no_session_id = false;  // send no session_id (the server then re-encodes every goal on every request)
  uint64_t seed = 1;           // seed for candidates, arrivals and planning
  // Non-empty: open-loop runs at each of these rates (requests/s), one after another; their summaries are
  // printed as one JSON array.
  std::vector<double> sweep_rates;
  std::string
      plot;  // with sweep_rates: a PNG of latency (p50, p99) and refusals vs offered load; empty: none
};

// InvalidArgument, naming the flag, for options that do not go together: plot without sweep_rates,
// stream mode with rate or sweep_rates, period_ms with rate or sweep_rates. Single values' ranges are the
// flags' checks, not repeated here.
absl::Status ValidateLoadgenOptions(const LoadgenOptions& options);

}  // namespace sparseplan::loadtest

#endif  // SPARSEPLAN_LOADTEST_LOADGEN_OPTIONS_H_
