// sparseplan-robot: a simulated robot (a MuJoCo env of sim/) driven at a fixed control rate by a
// planning server through Planner.Stream, in the SmolVLA async pattern. Runs N episodes with goals from
// the env's sampler and reports per episode: success (judged here from the env after acting; never sent
// to the planner), steps, action latency p50/p99, queue underruns and the drop ratio the server used.
//
//   sparseplan-robot --target 127.0.0.1:50051 --env pointmaze --episodes 3 --samples 30 --iterations 3
//   sparseplan-robot --proposals expert --candidates 8 --json --video /tmp/ep.mp4 --action-log /tmp/a.tsv
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/synchronization/mutex.h"
#include "client/async_robot.h"
#include "client/episode_media.h"
#include "client/expert_proposals.h"
#include "client/grpc_stream_transport.h"
#include "client/planner_client.h"
#include "client/report_json.h"
#include "client/sim_robot.h"
#include "nlohmann/json.hpp"
#include "sim/env_registry.h"
#include "sim/random.h"

namespace {

namespace client = sparseplan::client;
namespace sim = sparseplan::sim;
namespace v1 = sparseplan::v1;
using nlohmann::json;

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

struct RobotFlags {
  // Connection.
  client::PlannerClientOptions channel;
  double deadline_s = 10;
  // Robot and episodes.
  std::string env = "pointmaze", variant, assets;
  int episodes = 3;
  int64_t steps = 100;
  uint64_t seed = 0;
  double fps = 0;  // 0: the env's own rate (1 / control_dt)
  int size = 0;    // 0: the model's image size
  std::string image_encoding = "png";
  // Planning.
  std::string model, model_version, session_prefix = "sparseplan-robot";
  int horizon = 5, samples = 0, topk = 0, iterations = 0;
  bool warm_start = false;
  std::optional<float> drop_ratio;
  std::optional<double> latency_budget_ms;
  double budget_fraction = 0.7;
  double stop_cost = -1;
  std::string selector;
  // The async loop.
  double threshold = 0.5;
  std::string aggregate = "weighted_average";
  int chunk_size = 0;
  bool align = false;
  bool no_queued_actions = false;
  double reply_timeout_s = 10, reconnect_timeout_s = 30;
  // Proposals.
  std::string proposals = "none";
  int candidates = 8;
  double proposal_noise = 0.1;
  client::PlannerClientOptions proposer;
  // Output.
  bool json = false, quiet = false;
  std::string action_log, video;
  int video_size = 256;
};

int Fail(const std::string& message, int code = 1) {
  std::cerr << "sparseplan-robot: " << message << "\n";
  return code;
}

int RunRobot(const RobotFlags& f) {
  // --target a,b,...: replicas in failover order, each with the same channel options.
  std::vector<std::unique_ptr<client::PlannerClient>> replicas;
  for (absl::string_view target : absl::StrSplit(f.channel.target, ',', absl::SkipEmpty())) {
    client::PlannerClientOptions options = f.channel;
    options.target = std::string(target);
    auto replica = client::PlannerClient::Create(options);
    if (!replica.ok()) return Fail(std::string(replica.status().message()), 2);
    replicas.push_back(std::move(*replica));
  }
  if (replicas.empty()) return Fail("--target: no server given", 2);
  std::unique_ptr<client::PlannerClient>* planner = &replicas.front();
  v1::ModelRef ref;
  ref.set_name(f.model.empty() ? "default" : f.model);
  ref.set_version(f.model_version);
  auto model = (*planner)->DescribeModel(ref, absl::Seconds(f.deadline_s));
  if (!model.ok()) {
    std::string hint;
    if (model.status().code() == absl::StatusCode::kUnauthenticated ||
        model.status().code() == absl::StatusCode::kPermissionDenied) {
      hint = " (check --api-key or $SPARSEPLAN_API_KEY)";
    } else if (model.status().code() == absl::StatusCode::kUnavailable) {
      hint = absl::StrCat(" (is a server listening on ", f.channel.target, "?)");
    }
    return Fail(absl::StrCat(model.status().ToString(), hint));
  }

  sim::EnvOptions env_options;
  env_options.image_size = f.size > 0 ? f.size : model->image_size();
  env_options.variant = f.variant;
  env_options.assets_dir = f.assets;
  auto env = sim::MakeEnv(f.env, env_options);
  if (!env.ok()) return Fail(absl::StrCat("--env: ", env.status().message()), 2);
  if ((*env)->action_dim() != model->action_dim() || (*env)->proprio_dim() != model->proprio_dim()) {
    return Fail(absl::StrCat("model '", model->name(), "' takes ", model->action_dim(), "-d actions and ",
                             model->proprio_dim(), "-d proprio; env '", f.env, "' has ", (*env)->action_dim(),
                             " and ", (*env)->proprio_dim()),
                2);
  }
  const int fs = model->frameskip();
  const double fps = f.fps > 0 ? f.fps : 1.0 / (*env)->control_dt();

  client::AsyncRobotOptions options;
  options.action_dim = (*env)->action_dim();
  options.chunk_size_threshold = f.threshold;
  auto aggregate = client::ParseAggregateFn(f.aggregate, "--aggregate");
  if (!aggregate.ok()) return Fail(std::string(aggregate.status().message()), 2);
  options.aggregate = *aggregate;
  auto encoding = client::ParseImageEncoding(f.image_encoding, "--image-encoding");
  if (!encoding.ok()) return Fail(std::string(encoding.status().message()), 2);
  options.image_encoding = *encoding;
  options.control_period = absl::Seconds(1.0 / fps);
  options.chunk_size = f.chunk_size;
  options.align_to_frameskip = f.align;
  options.queued_actions = !f.no_queued_actions;
  // By default each observation's budget is how long the queue lasts; an explicit drop ratio or fixed
  // budget is the user's choice and is kept.
  options.latency_budget_fraction = f.drop_ratio || f.latency_budget_ms ? 0.0 : f.budget_fraction;
  options.proposal_chunk_length = f.horizon * fs;
  options.stop_cost = f.stop_cost;
  const sim::ActionBounds bounds = (*env)->action_bounds();
  for (int a = 0; a < options.action_dim; ++a) {
    options.action_low.push_back(static_cast<float>(std::max<double>(bounds.low[a], model->action_low(a))));
    options.action_high.push_back(
        static_cast<float>(std::min<double>(bounds.high[a], model->action_high(a))));
  }
  options.reply_timeout = absl::Seconds(f.reply_timeout_s);
  options.reconnect_timeout = absl::Seconds(f.reconnect_timeout_s);
  options.seed = f.seed;

  // Proposal source.
  std::unique_ptr<client::ExpertProposalSource> expert;
  std::unique_ptr<client::GrpcProposalSource> remote;
  client::ProposalSource* proposals = nullptr;
  if (f.proposals == "expert") {
    sim::EnvOptions planning_options = env_options;
    planning_options.render = false;
    auto planning_env = sim::MakeEnv(f.env, planning_options);
    if (!planning_env.ok()) return Fail(std::string(planning_env.status().message()));
    client::ExpertProposalOptions eo;
    eo.num_candidates = f.candidates;
    eo.noise = f.proposal_noise;
    eo.seed = f.seed;
    auto source = client::ExpertProposalSource::Create(**env, std::move(*planning_env), f.variant, eo);
    if (!source.ok()) return Fail(absl::StrCat("--proposals expert: ", source.status().message()), 2);
    expert = std::move(*source);
    proposals = expert.get();
  } else if (f.proposals == "grpc") {
    client::GrpcProposalOptions go;
    go.channel = f.proposer;
    go.num_candidates = f.candidates;
    auto source = client::GrpcProposalSource::Create(go);
    if (!source.ok()) return Fail(absl::StrCat("--proposer-*: ", source.status().message()), 2);
    remote = std::move(*source);
    proposals = remote.get();
  }

  std::ofstream action_log;
  if (!f.action_log.empty()) {
    action_log.open(f.action_log);
    if (!action_log) return Fail(absl::StrCat("--action-log: cannot write '", f.action_log, "'"), 2);
    action_log << "# episode\ttimestep\tsource\tchunk_observation\taction...\n";
  }

  v1::PlanningSettings settings;
  settings.mutable_cem()->set_horizon(f.horizon);
  settings.mutable_cem()->set_samples(f.samples);
  settings.mutable_cem()->set_topk(f.topk);
  settings.mutable_cem()->set_iterations(f.iterations);
  settings.mutable_cem()->set_warm_start(f.warm_start);
  if (f.drop_ratio) settings.set_drop_ratio(*f.drop_ratio);
  if (f.latency_budget_ms) settings.set_latency_budget_ms(*f.latency_budget_ms);
  settings.set_selector(f.selector);

  std::ostream& human = f.json ? std::cerr : std::cout;
  if (!f.quiet) {
    human << absl::StrFormat(
        "sparseplan-robot: %s at %.1f Hz against %s (model %s v%s, %s), %d episode(s) of %d steps, proposals "
        "%s\n",
        f.env, fps, f.channel.target, model->name(), model->version(), model->source(), f.episodes, f.steps,
        f.proposals == "none" ? "none (server CEM)" : f.proposals);
  }
  client::SteadyClock clock;
  std::vector<client::PlannerClient*> servers;
  for (auto& r : replicas) servers.push_back(r.get());
  client::GrpcStreamTransport transport(servers, clock);
  json episodes = json::array();
  std::vector<double> all_latency, all_server, all_overhead;
  int64_t total_steps = 0, total_underruns = 0, total_reconnects = 0;
  int successes = 0, reached_count = 0, ran = 0;
  for (int e = 0; e < f.episodes && !g_stop; ++e) {
    const uint64_t reset_seed = sim::MixSeed(f.seed, 2 * e), goal_seed = sim::MixSeed(f.seed, 2 * e + 1);
    auto initial = (*env)->Reset(reset_seed);
    if (!initial.ok()) return Fail(std::string(initial.status().message()));
    const std::vector<double> goal_state = (*env)->SampleGoalState(sim::MixSeed(goal_seed, 0));
    // The goal as the planner sees it: its frame and proprio, rendered from the goal state.
    const std::vector<double> start_state = (*env)->State();
    std::vector<uint8_t> goal_rgb(static_cast<size_t>(env_options.image_size) * env_options.image_size * 3);
    if (absl::Status st = (*env)->SetState(goal_state); !st.ok()) return Fail(std::string(st.message()));
    if (absl::Status st = (*env)->Render(goal_rgb); !st.ok()) return Fail(std::string(st.message()));
    const std::vector<double> goal_proprio = (*env)->Proprio();
    if (absl::Status st = (*env)->SetState(start_state); !st.ok()) return Fail(std::string(st.message()));
    if (expert) {
      if (absl::Status st = expert->SetGoal(goal_state, goal_seed); !st.ok())
        return Fail(std::string(st.message()));
    }

    client::EpisodeSpec spec;
    *spec.open.mutable_model() = ref;
    auto goal_image =
        client::EncodeImage(goal_rgb, env_options.image_size, env_options.image_size, *encoding);
    if (!goal_image.ok()) return Fail(std::string(goal_image.status().message()));
    *spec.open.mutable_goal()->mutable_image() = std::move(*goal_image);
    for (double p : goal_proprio) spec.open.mutable_goal()->add_proprio(static_cast<float>(p));
    *spec.open.mutable_settings() = settings;
    spec.open.mutable_settings()->set_seed(sim::MixSeed(f.seed, 1000 + e));
    spec.open.set_session_id(absl::StrCat(f.session_prefix, "-", f.seed, "-", e));
    spec.max_steps = f.steps;
    spec.stop = &g_stop;
    // "Reached": within the success radius at some step (the paper's early-stop protocol), judged here
    // from the env for this report only, like the final success below.
    bool reached = false;
    spec.on_execute = [&action_log, &reached, &env, &goal_state, e](const client::ExecutedAction& x) {
      if (!x.arrived && (*env)->IsSuccess(goal_state)) reached = true;  // while acting, not holding
      if (!action_log.is_open()) return;
      action_log << e << '\t' << x.timestep << '\t' << (x.arrived ? "arrived" : x.held ? "hold" : "chunk") << '\t'
                 << x.chunk_observation;
      for (float v : x.action) action_log << '\t' << v;
      action_log << std::endl;  // flushed per action: the log is complete even if the robot dies
    };
    client::SimRobot robot(**env, std::move(*initial), !f.video.empty());
    client::AsyncRobot loop(options, clock, transport, robot, proposals);
    auto report = loop.RunEpisode(spec);
    if (action_log.is_open()) action_log.flush();
    if (!report.ok()) {
      std::string hint;
      if (report.status().code() == absl::StatusCode::kUnauthenticated) hint = " (check --api-key)";
      return Fail(absl::StrCat("episode ", e, ": ", report.status().ToString(), hint));
    }
    ++ran;
    // Judged from the env after acting, for this report only.
    const bool success = (*env)->IsSuccess(goal_state);
    const double distance = (*env)->DistanceToGoal(goal_state);
    reached = reached || success;
    successes += success;
    reached_count += reached;
    total_steps += report->steps;
    total_underruns += report->underruns;
    total_reconnects += report->reconnects;
    all_latency.insert(all_latency.end(), report->latency_ms.begin(), report->latency_ms.end());
    all_server.insert(all_server.end(), report->server_total_ms.begin(), report->server_total_ms.end());
    all_overhead.insert(all_overhead.end(), report->overhead_ms.begin(), report->overhead_ms.end());
    const double drop = client::Mean(report->drop_ratios);
    json ep = client::EpisodeReportJson(*report);
    ep["episode"] = e;
    ep["success"] = success;
    ep["reached"] = reached;
    ep["final_distance"] = distance;
    if (!f.video.empty()) {
      const std::string path = client::EpisodeMediaPath(f.video, e);
      if (absl::Status st = client::WriteEpisodeMedia(path, robot.frames(), goal_rgb, env_options.image_size,
                                                      f.video_size, fps);
          !st.ok()) {
        return Fail(absl::StrCat("--video: ", st.message()));
      }
      ep["video"] = path;
    }
    episodes.push_back(ep);
    if (!f.quiet) {
      human << absl::StrFormat(
          "episode %d: %-7s (reached: %s) steps %d  distance %.2f  latency p50 %.1f ms p99 %.1f ms (server p50 "
          "%.1f ms)  underruns %d  stale %d  drop ratio %.2f  reconnects %d%s\n",
          e, success ? "success" : "fail", reached ? "yes" : "no", report->steps, distance,
          client::Percentile(report->latency_ms, 50), client::Percentile(report->latency_ms, 99),
          client::Percentile(report->server_total_ms, 50), report->underruns, report->actions_stale, drop,
          report->reconnects,
          report->arrived_step >= 0 ? absl::StrCat("  arrived at step ", report->arrived_step).c_str() : "");
    }
  }
  json summary = {{"episodes", ran},
                  {"successes", successes},
                  {"reached", reached_count},
                  {"success_rate", ran ? static_cast<double>(successes) / ran : 0.0},
                  {"steps", total_steps},
                  {"latency_ms", client::LatencySummary(all_latency)},
                  {"server_total_ms", client::LatencySummary(all_server)},
                  {"overhead_ms", client::LatencySummary(all_overhead)},
                  {"underruns", total_underruns},
                  {"underrun_ratio", total_steps ? static_cast<double>(total_underruns) / total_steps : 0.0},
                  {"reconnects", total_reconnects}};
  if (f.json) {
    json out = {
        {"env", f.env},
        {"target", f.channel.target},
        {"model", model->name()},
        {"model_version", model->version()},
        {"model_source", model->source()},
        {"control_hz", fps},
        {"proposals", f.proposals},
        {"threshold", f.threshold},
        {"aggregate", f.aggregate},
        {"cem",
         {{"horizon", f.horizon}, {"samples", f.samples}, {"topk", f.topk}, {"iterations", f.iterations}}},
        {"episodes", episodes},
        {"summary", summary}};
    std::cout << out.dump(2) << "\n";
  } else if (!f.quiet) {
    human << absl::StrFormat(
        "summary: %d/%d successful at the end (%.0f%%), %d/%d reached the goal, action latency p50 %.1f ms "
        "p99 %.1f ms (server p50 %.1f ms, client + network p50 %.1f ms), underruns %d of %d steps, "
        "reconnects %d\n",
        successes, ran, ran ? 100.0 * successes / ran : 0.0, reached_count, ran, client::Percentile(all_latency, 50),
        client::Percentile(all_latency, 99), client::Percentile(all_server, 50),
        client::Percentile(all_overhead, 50), total_underruns, total_steps, total_reconnects);
  }
  return g_stop ? 130 : 0;
}

void AddChannelFlags(CLI::App& app, client::PlannerClientOptions* o, const std::string& prefix,
                     const std::string& what) {
  app.add_option("--" + prefix + "target", o->target,
                 what + " host:port" +
                     (prefix.empty() ? std::string(" (several, comma-separated: replicas; a broken stream re-opens "
                                                   "its session on the next)")
                                     : std::string()))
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
  RobotFlags f;
  CLI::App app{
      "sparseplan-robot: drives a simulated robot (MuJoCo env) against a planning server in the SmolVLA "
      "async "
      "pattern and reports success, latency and underruns per episode"};
  AddChannelFlags(app, &f.channel, "", "planning server");
  app.add_option("--deadline-s", f.deadline_s, "deadline of unary calls (Models.Describe)")
      ->capture_default_str();
  app.add_option("--env", f.env, "pointmaze, wall, pusht or blockpush")->capture_default_str();
  app.add_option("--variant", f.variant, "env layout variant (pointmaze: umaze, medium)");
  app.add_option("--assets", f.assets, "MJCF folder (default: $SPARSEPLAN_SIM_ASSETS or the source tree)");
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
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help is 0; every usage error is 2
  }
  if (f.channel.api_key.empty()) {
    if (const char* key = std::getenv("SPARSEPLAN_API_KEY")) f.channel.api_key = key;
  }
  if (f.assets.empty()) {
    if (const char* dir = std::getenv("SPARSEPLAN_SIM_ASSETS")) f.assets = dir;
  }
  f.channel.deadline = absl::Seconds(f.deadline_s);
  if (f.drop_ratio && f.latency_budget_ms)
    return Fail("--drop-ratio and --latency-budget-ms exclude each other", 2);
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);
  return RunRobot(f);
}
