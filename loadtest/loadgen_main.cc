// sparseplan-loadgen: drives a planning server with many synthetic robots and reports latency
// percentiles, throughput and errors by code (closed loop, paced, open-loop Poisson arrivals, rate
// sweeps; rank, plan or stream calls). This file parses the flags; the load generator is
// loadtest/loadgen.h.
#include <iostream>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "cli/command_line.h"
#include "loadtest/loadgen.h"
#include "loadtest/loadgen_options.h"

int main(int argc, char** argv) {
  // Debian builds Abseil without NDEBUG, which turns on Mutex deadlock detection: every Lock then
  // updates a process-wide lock graph under a global mutex (measured: ~5% of the gRPC threads' time
  // under load). Tests keep it on; the binaries turn it off.
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  sparseplan::loadtest::LoadgenOptions f;
  CLI::App app{"sparseplan-loadgen: many simulated robots against a planning server"};
  app.add_option("--target", f.target,
                 "server host:port, or a gRPC target URI (ipv4:ADDR,ADDR; dns:///NAME:PORT)");
  app.add_option(
         "--load-balancing", f.load_balancing,
         "gRPC policy over the target's addresses: round_robin (robots spread over replicas) or pick_first")
      ->check(CLI::IsMember({"round_robin", "pick_first"}))
      ->capture_default_str();
  app.add_option(
         "--mode", f.mode,
         "rank (K given candidates), plan (server-side CEM) or stream (one Planner.Stream session per "
         "robot ranking K candidates per observation; closed loop only)")
      ->check(CLI::IsMember({"rank", "plan", "stream"}));
  app.add_option("--robots", f.robots, "concurrent robots (closed loop) or client threads (open loop)")
      ->check(CLI::Range(1, 4096));
  app.add_option("--duration-s", f.duration_s, "measured seconds")->check(CLI::Range(0.1, 86400.0));
  app.add_option("--warmup-s", f.warmup_s, "unmeasured seconds first")->check(CLI::Range(0.0, 3600.0));
  app.add_option("--rate", f.rate, "open loop: Poisson arrivals per second over all robots (0: closed loop)")
      ->check(CLI::Range(0.0, 1e6));
  app.add_option(
         "--period-ms", f.period_ms,
         "closed loop: each robot sends at most one request per period, like a robot at its control rate "
         "(0: back to back)")
      ->check(CLI::Range(0.0, 3.6e6));
  app.add_option("--candidates", f.candidates, "K candidates per Rank")->check(CLI::Range(1, 4096));
  app.add_option("--horizon", f.horizon, "H planned steps")->check(CLI::Range(1, 64));
  app.add_option("--drop-ratio", f.drop_ratio, "token drop ratio")->check(CLI::Range(0.0, 0.99));
  app.add_option("--cem-samples", f.cem_samples, "CEM samples (plan mode)");
  app.add_option("--cem-topk", f.cem_topk, "CEM elites (plan mode)");
  app.add_option("--cem-iterations", f.cem_iterations, "CEM iterations (plan mode)");
  app.add_option("--deadline-ms", f.deadline_ms, "per-request deadline");
  app.add_option("--model", f.model, "model name (default: the server's default)");
  app.add_option("--api-key", f.api_key, "x-api-key to send");
  app.add_option("--tls-ca", f.tls_ca, "PEM CA: connect with TLS");
  app.add_option("--seed", f.seed, "seed for candidates and planning");
  app.add_flag("--json", f.json, "print one JSON object");
  app.add_flag("--no-session-id", f.no_session_id,
               "send no session_id (the server then re-encodes every robot's goal on every request)");
  app.add_option("--sweep-rates", f.sweep_rates,
                 "open-loop runs at each of these rates (requests/s), one after another: a JSON array of "
                 "summaries on stdout")
      ->delimiter(',')
      ->check(CLI::PositiveNumber);
  app.add_option("--plot", f.plot,
                 "with --sweep-rates: write latency (p50, p99) and refusals vs offered load as PNG");
  if (auto exit_status = sparseplan::cli::ParseCommandLine(app, argc, argv, "sparseplan-loadgen"))
    return *exit_status;
  if (absl::Status st = sparseplan::loadtest::ValidateLoadgenOptions(f); !st.ok()) {
    std::cerr << "sparseplan-loadgen: " << st.message() << "\n";
    return 2;
  }
  if (absl::Status st = sparseplan::loadtest::RunLoadgen(f, std::cout, std::cerr); !st.ok()) {
    std::cerr << "sparseplan-loadgen: " << st.message() << "\n";
    return 1;
  }
  return 0;
}
