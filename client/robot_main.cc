// sparseplan-robot: a simulated robot (a MuJoCo env of sim/) driven at a fixed control rate by a
// planning server through Planner.Stream, in the SmolVLA async pattern. Runs N episodes with goals from
// the env's sampler and reports per episode: success (judged here from the env after acting; never sent
// to the planner), steps, action latency p50/p99, queue underruns and the drop ratio the server used.
// This file parses the flags; the run itself is client/robot_run.h.
//
//   sparseplan-robot --target 127.0.0.1:50051 --env pointmaze --episodes 3 --samples 30 --iterations 3
//   sparseplan-robot --proposals expert --candidates 8 --json --video /tmp/ep.mp4 --action-log /tmp/a.tsv
#include <signal.h>

#include <atomic>
#include <cstdlib>
#include <iostream>
#include <string>

#include "CLI/CLI.hpp"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "cli/command_line.h"
#include "cli/installed_data.h"
#include "client/planner_client.h"
#include "client/robot_run.h"

namespace {

namespace client = sparseplan::client;

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

int Fail(const std::string& message, int code = 1) {
  std::cerr << "sparseplan-robot: " << message << "\n";
  return code;
}

void AddChannelFlags(CLI::App& app, client::PlannerClientOptions* o, const std::string& prefix,
                     const std::string& what) {
  app.add_option(
         "--" + prefix + "target", o->target,
         what + " host:port" +
             (prefix.empty() ? std::string(" (several, comma-separated: replicas; a broken stream re-opens "
                                           "its session on the next), or a gRPC target URI balanced by "
                                           "--load-balancing (ipv4:ADDR,ADDR; dns:///NAME:PORT)")
                             : std::string()))
      ->capture_default_str();
  app.add_option("--" + prefix + "load-balancing", o->load_balancing,
                 "gRPC policy over the target's addresses: round_robin (calls spread over replicas) or "
                 "pick_first")
      ->check(CLI::IsMember({"round_robin", "pick_first"}))
      ->capture_default_str();
  app.add_option("--" + prefix + "api-key", o->api_key,
                 prefix.empty() ? "API key sent as x-api-key (default: $SPARSEPLAN_API_KEY)"
                                : "API key sent as x-api-key");
  app.add_flag("--" + prefix + "tls", o->tls,
               "connect with TLS (system roots unless --" + prefix + "tls-ca)");
  app.add_option("--" + prefix + "tls-ca", o->tls_ca_file, "PEM CA to verify the server (implies TLS)");
  app.add_option("--" + prefix + "tls-cert", o->tls_cert_file, "PEM client certificate (mutual TLS)");
  app.add_option("--" + prefix + "tls-key", o->tls_key_file, "PEM client private key (mutual TLS)");
  app.add_option("--" + prefix + "tls-server-name", o->tls_server_name,
                 "name expected in the server certificate");
}

}  // namespace

int main(int argc, char** argv) {
  // Debian builds Abseil without NDEBUG, which turns on Mutex deadlock detection: every Lock then
  // updates a process-wide lock graph under a global mutex (measured: ~5% of the gRPC threads' time
  // under load). Tests keep it on; the binaries turn it off.
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  client::RobotRunOptions f;
  double deadline_s = 10;
  CLI::App app{
      "sparseplan-robot: drives a simulated robot (MuJoCo env) against a planning server in the SmolVLA "
      "async "
      "pattern and reports success, latency and underruns per episode"};
  AddChannelFlags(app, &f.channel, "", "planning server");
  app.add_option("--deadline-s", deadline_s, "deadline of unary calls (Models.Describe)")
      ->capture_default_str();
  app.add_option("--env", f.env, "pointmaze, wall, pusht or blockpush")->capture_default_str();
  app.add_option("--variant", f.variant, "env layout variant (pointmaze: umaze, medium)");
  app.add_option(
      "--assets", f.assets,
      "MJCF folder (default: $SPARSEPLAN_SIM_ASSETS, else the installed copy, else the source tree's)");
  app.add_option("--episodes", f.episodes, "episodes to run")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  app.add_option("--steps", f.steps, "actions per episode")
      ->check(CLI::Range(int64_t{1}, int64_t{1} << 40))
      ->capture_default_str();
  app.add_option("--seed", f.seed, "seed of episode starts, goals, planning and proposals")
      ->capture_default_str();
  app.add_option("--fps", f.fps, "control rate in Hz (0: the env's own, 1 / control_dt)")
      ->check(CLI::Range(0.0, 10000.0));
  app.add_option("--size", f.size, "frame size (0: the model's image size)")->check(CLI::Range(0, 4096));
  app.add_option("--image-encoding", f.image_encoding, "png, jpeg or raw")->capture_default_str();
  app.add_option("--model", f.model, "model name (default: the server's 'default')");
  app.add_option("--model-version", f.model_version, "model version (default: the latest loaded)");
  app.add_option("--session-prefix", f.session_prefix, "session ids are <prefix>-<seed>-<episode>")
      ->capture_default_str();
  app.add_option("--horizon", f.horizon, "planned steps H (each frameskip actions)")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--samples", f.samples, "CEM samples per iteration (0: server default 100)")
      ->check(CLI::Range(0, 4096));
  app.add_option("--topk", f.topk, "CEM elites (0: server default 10)")->check(CLI::Range(0, 4096));
  app.add_option("--iterations", f.iterations, "CEM iterations (0: server default 10)")
      ->check(CLI::Range(0, 1000));
  app.add_flag("--warm-start", f.warm_start, "CEM starts from the previous plan, shifted");
  app.add_option("--drop-ratio", f.drop_ratio, "fraction of patch tokens dropped, in [0, 1)")
      ->check(CLI::Range(0.0, 0.99));
  app.add_option("--latency-budget-ms", f.latency_budget_ms,
                 "let the server pick the drop ratio to fit this budget");
  app.add_option("--stop-cost", f.stop_cost,
                 "arrived (stop observing, hold still) once a chunk's observed cost is below this; < 0: the "
                 "threshold the server reports for its model (its stop.json), 0: never")
      ->capture_default_str();
  app.add_option("--budget-fraction", f.budget_fraction,
                 "each observation asks for its plan within this fraction of the time its queue lasts "
                 "(the first, with no queue yet: of --reply-timeout-s); the server fits drop ratio and CEM "
                 "iterations; 0: off; off with --drop-ratio or --latency-budget-ms")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--selector", f.selector,
                 "token selector: full, random, fixed, lhs, attention (default random)");
  app.add_option("--threshold", f.threshold, "g: observe when queue / chunk size <= g")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--aggregate", f.aggregate, "weighted_average, latest_only, average or conservative")
      ->capture_default_str();
  app.add_option("--chunk-size", f.chunk_size, "actions per chunk (0: H * frameskip)")
      ->check(CLI::Range(0, 1 << 16));
  app.add_flag("--align-observations", f.align,
               "observe only frameskip steps after the previous observation");
  app.add_flag("--no-queued-actions", f.no_queued_actions,
               "do not send the queued actions the robot executes before a reply arrives (real-time chunking "
               "off: the server plans from the observed frame as if its plan's first rows were executed)");
  app.add_option("--reply-timeout-s", f.reply_timeout_s,
                 "an unanswered observation breaks the stream after this")
      ->check(CLI::Range(0.01, 3600.0))
      ->capture_default_str();
  app.add_option("--reconnect-timeout-s", f.reconnect_timeout_s, "give up after this long without a chunk")
      ->check(CLI::Range(0.01, 86400.0))
      ->capture_default_str();
  app.add_option("--proposals", f.proposals,
                 "none (server CEM), expert (noisy scripted expert) or grpc (a Proposer)")
      ->check(CLI::IsMember({"none", "expert", "grpc"}))
      ->capture_default_str();
  app.add_option("--candidates", f.candidates, "K proposals per observation")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  app.add_option("--proposal-noise", f.proposal_noise, "expert action noise std")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  AddChannelFlags(app, &f.proposer, "proposer-", "Proposer service (--proposals grpc)");
  app.add_flag("--json", f.json, "print one JSON summary on stdout (progress lines go to stderr)");
  app.add_flag("--quiet", f.quiet, "no progress lines");
  app.add_option("--action-log", f.action_log,
                 "write every executed action: episode, timestep, source, chunk, action");
  app.add_option("--video", f.video, "write each episode as <path>-<episode>.mp4 (or a .png contact sheet)");
  app.add_option("--video-size", f.video_size, "video frame size")
      ->check(CLI::Range(16, 4096))
      ->capture_default_str();
  if (auto exit_status = sparseplan::cli::ParseCommandLine(app, argc, argv, "sparseplan-robot"))
    return *exit_status;
  if (f.channel.api_key.empty()) {
    if (const char* key = std::getenv("SPARSEPLAN_API_KEY")) f.channel.api_key = key;
  }
  f.assets = sparseplan::cli::SimAssetsDir(f.assets);
  f.channel.deadline = absl::Seconds(deadline_s);
  if (f.drop_ratio && f.latency_budget_ms)
    return Fail("--drop-ratio and --latency-budget-ms exclude each other", 2);
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);
  return client::RunRobot(f, g_stop, std::cout, std::cerr);
}
