#include "client/robot_run.h"

#include <algorithm>
#include <fstream>
#include <memory>
#include <utility>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "client/async_robot.h"
#include "client/episode_media.h"
#include "client/expert_proposals.h"
#include "client/grpc_stream_transport.h"
#include "client/report_json.h"
#include "client/sim_robot.h"
#include "core/ops/percentile.h"
#include "nlohmann/json.hpp"
#include "sim/env_registry.h"
#include "sim/random.h"

namespace sparseplan::client {
namespace {

using nlohmann::json;

int Fail(std::ostream& err, absl::string_view message, int code = 1) {
  err << "sparseplan-robot: " << message << "\n";
  return code;
}

// One PlannerClient per comma-separated host:port of channel.target, in failover order. A gRPC target
// URI ("ipv4:10.0.0.1:50051,10.0.0.2:50051", "dns:///sparseplan:50051") is one channel that balances over
// its addresses itself (round_robin by default), so it is not split.
absl::StatusOr<std::vector<std::unique_ptr<PlannerClient>>> ConnectReplicas(
    const PlannerClientOptions& channel) {
  std::vector<std::unique_ptr<PlannerClient>> replicas;
  const bool uri = absl::StrContains(channel.target, ":///") || absl::StartsWith(channel.target, "ipv4:") ||
                   absl::StartsWith(channel.target, "ipv6:") || absl::StartsWith(channel.target, "unix:");
  const std::vector<std::string> targets =
      uri ? std::vector<std::string>{channel.target}
          : std::vector<std::string>(absl::StrSplit(channel.target, ',', absl::SkipEmpty()));
  for (const std::string& target : targets) {
    PlannerClientOptions options = channel;
    options.target = std::string(target);
    auto replica = PlannerClient::Create(options);
    if (!replica.ok()) return replica.status();
    replicas.push_back(std::move(*replica));
  }
  if (replicas.empty()) return absl::InvalidArgumentError("--target: no server given");
  return replicas;
}

// Models.Describe's failure with a hint at the likely cause.
std::string DescribeFailure(const absl::Status& status, const std::string& target) {
  std::string hint;
  if (status.code() == absl::StatusCode::kUnauthenticated ||
      status.code() == absl::StatusCode::kPermissionDenied) {
    hint = " (check --api-key or $SPARSEPLAN_API_KEY)";
  } else if (status.code() == absl::StatusCode::kUnavailable) {
    hint = absl::StrCat(" (is a server listening on ", target, "?)");
  }
  return absl::StrCat(status.ToString(), hint);
}

// The async loop's options for `env` planned by `model` at `fps` Hz. Errors name the flag.
absl::StatusOr<AsyncRobotOptions> LoopOptions(const RobotRunOptions& o, const sim::Env& env,
                                              const v1::ModelDescription& model, double fps) {
  AsyncRobotOptions options;
  options.action_dim = env.action_dim();
  options.chunk_size_threshold = o.threshold;
  auto aggregate = ParseAggregateFn(o.aggregate, "--aggregate");
  if (!aggregate.ok()) return aggregate.status();
  options.aggregate = *aggregate;
  auto encoding = ParseImageEncoding(o.image_encoding, "--image-encoding");
  if (!encoding.ok()) return encoding.status();
  options.image_encoding = *encoding;
  options.control_period = absl::Seconds(1.0 / fps);
  options.chunk_size = o.chunk_size;
  options.align_to_frameskip = o.align;
  options.queued_actions = !o.no_queued_actions;
  // By default each observation's budget is how long the queue lasts; an explicit drop ratio or fixed
  // budget is the user's choice and is kept.
  options.latency_budget_fraction = o.drop_ratio || o.latency_budget_ms ? 0.0 : o.budget_fraction;
  options.proposal_chunk_length = o.horizon * model.frameskip();
  options.stop_cost = o.stop_cost;
  const sim::ActionBounds bounds = env.action_bounds();
  for (int a = 0; a < options.action_dim; ++a) {
    options.action_low.push_back(static_cast<float>(std::max<double>(bounds.low[a], model.action_low(a))));
    options.action_high.push_back(static_cast<float>(std::min<double>(bounds.high[a], model.action_high(a))));
  }
  options.reply_timeout = absl::Seconds(o.reply_timeout_s);
  options.reconnect_timeout = absl::Seconds(o.reconnect_timeout_s);
  options.seed = o.seed;
  return options;
}

v1::PlanningSettings SessionSettings(const RobotRunOptions& o) {
  v1::PlanningSettings settings;
  settings.mutable_cem()->set_horizon(o.horizon);
  settings.mutable_cem()->set_samples(o.samples);
  settings.mutable_cem()->set_topk(o.topk);
  settings.mutable_cem()->set_iterations(o.iterations);
  settings.mutable_cem()->set_warm_start(o.warm_start);
  if (o.drop_ratio) settings.set_drop_ratio(*o.drop_ratio);
  if (o.latency_budget_ms) settings.set_latency_budget_ms(*o.latency_budget_ms);
  settings.set_selector(o.selector);
  return settings;
}

// What every episode of a run shares (borrowed from RunRobot's frame).
struct RunContext {
  const RobotRunOptions& o;
  const std::atomic<bool>& stop;
  const v1::ModelRef& ref;
  const v1::PlanningSettings& settings;
  const AsyncRobotOptions& loop_options;
  int image_size;
  double fps;
  sim::Env& env;
  ExpertProposalSource* expert;  // null unless proposals "expert"
  ProposalSource* proposals;     // null: the server runs CEM
  Clock& clock;
  ChunkTransport& transport;
  std::ofstream& action_log;  // not open: no log
};

// Sums over the episodes that ran.
struct RunTotals {
  std::vector<double> latency, server, overhead;
  int64_t steps = 0, underruns = 0, reconnects = 0;
  int successes = 0, reached = 0, ran = 0;
};

// Episode `e`: reset, goal, the async loop, the verdict from the env; adds to `totals` and returns the
// episode's JSON report. Errors carry the message sparseplan-robot prints.
absl::StatusOr<json> RunEpisode(const RunContext& c, int e, RunTotals& totals, std::ostream& human) {
  const RobotRunOptions& o = c.o;
  sim::Env& env = c.env;
  const uint64_t reset_seed = sim::MixSeed(o.seed, 2 * e), goal_seed = sim::MixSeed(o.seed, 2 * e + 1);
  auto initial = env.Reset(reset_seed);
  if (!initial.ok()) return initial.status();
  const std::vector<double> goal_state = env.SampleGoalState(sim::MixSeed(goal_seed, 0));
  // The goal as the planner sees it: its frame and proprio, rendered from the goal state.
  const std::vector<double> start_state = env.State();
  std::vector<uint8_t> goal_rgb(static_cast<size_t>(c.image_size) * c.image_size * 3);
  if (absl::Status st = env.SetState(goal_state); !st.ok()) return st;
  if (absl::Status st = env.Render(goal_rgb); !st.ok()) return st;
  const std::vector<double> goal_proprio = env.Proprio();
  if (absl::Status st = env.SetState(start_state); !st.ok()) return st;
  if (c.expert) {
    if (absl::Status st = c.expert->SetGoal(goal_state, goal_seed); !st.ok()) return st;
  }

  EpisodeSpec spec;
  *spec.open.mutable_model() = c.ref;
  auto goal_image = EncodeImage(goal_rgb, c.image_size, c.image_size, c.loop_options.image_encoding);
  if (!goal_image.ok()) return goal_image.status();
  *spec.open.mutable_goal()->mutable_image() = std::move(*goal_image);
  for (double p : goal_proprio) spec.open.mutable_goal()->add_proprio(static_cast<float>(p));
  *spec.open.mutable_settings() = c.settings;
  spec.open.mutable_settings()->set_seed(sim::MixSeed(o.seed, 1000 + e));
  spec.open.set_session_id(absl::StrCat(o.session_prefix, "-", o.seed, "-", e));
  spec.max_steps = o.steps;
  spec.stop = &c.stop;
  // "Reached": within the success radius at some step (the paper's early-stop protocol), judged here
  // from the env for this report only, like the final success below.
  bool reached = false;
  std::ofstream& action_log = c.action_log;
  spec.on_execute = [&action_log, &reached, &env, &goal_state, e](const ExecutedAction& x) {
    if (!x.arrived && env.IsSuccess(goal_state)) reached = true;  // while acting, not holding
    if (!action_log.is_open()) return;
    action_log << e << '\t' << x.timestep << '\t'
               << (x.arrived ? "arrived"
                   : x.held  ? "hold"
                             : "chunk")
               << '\t' << x.chunk_observation;
    for (float v : x.action) action_log << '\t' << v;
    action_log << std::endl;  // flushed per action: the log is complete even if the robot dies
  };
  SimRobot robot(env, std::move(*initial), !o.video.empty());
  AsyncRobot loop(c.loop_options, c.clock, c.transport, robot, c.proposals);
  auto report = loop.RunEpisode(spec);
  if (action_log.is_open()) action_log.flush();
  if (!report.ok()) {
    std::string hint;
    if (report.status().code() == absl::StatusCode::kUnauthenticated) hint = " (check --api-key)";
    return absl::Status(report.status().code(),
                        absl::StrCat("episode ", e, ": ", report.status().ToString(), hint));
  }
  ++totals.ran;
  // Judged from the env after acting, for this report only.
  const bool success = env.IsSuccess(goal_state);
  const double distance = env.DistanceToGoal(goal_state);
  reached = reached || success;
  totals.successes += success;
  totals.reached += reached;
  totals.steps += report->steps;
  totals.underruns += report->underruns;
  totals.reconnects += report->reconnects;
  totals.latency.insert(totals.latency.end(), report->latency_ms.begin(), report->latency_ms.end());
  totals.server.insert(totals.server.end(), report->server_total_ms.begin(), report->server_total_ms.end());
  totals.overhead.insert(totals.overhead.end(), report->overhead_ms.begin(), report->overhead_ms.end());
  const double drop = Mean(report->drop_ratios);
  json ep = EpisodeReportJson(*report);
  ep["episode"] = e;
  ep["success"] = success;
  ep["reached"] = reached;
  ep["final_distance"] = distance;
  if (!o.video.empty()) {
    const std::string path = EpisodeMediaPath(o.video, e);
    if (absl::Status st =
            WriteEpisodeMedia(path, robot.frames(), goal_rgb, c.image_size, o.video_size, c.fps);
        !st.ok()) {
      return absl::Status(st.code(), absl::StrCat("--video: ", st.message()));
    }
    ep["video"] = path;
  }
  if (!o.quiet) {
    human << absl::StrFormat(
        "episode %d: %-7s (reached: %s) steps %d  distance %.2f  latency p50 %.1f ms p99 %.1f ms (server p50 "
        "%.1f ms)  underruns %d  stale %d  drop ratio %.2f  reconnects %d%s\n",
        e, success ? "success" : "fail", reached ? "yes" : "no", report->steps, distance,
        Percentile(report->latency_ms, 50), Percentile(report->latency_ms, 99),
        Percentile(report->server_total_ms, 50), report->underruns, report->actions_stale, drop,
        report->reconnects,
        report->arrived_step >= 0 ? absl::StrCat("  arrived at step ", report->arrived_step).c_str() : "");
  }
  return ep;
}

// The --json document: the run's settings, every episode's report and the totals.
json RunJson(const RobotRunOptions& o, const v1::ModelDescription& model, double fps, json episodes,
             const RunTotals& t) {
  json summary = {{"episodes", t.ran},
                  {"successes", t.successes},
                  {"reached", t.reached},
                  {"success_rate", t.ran ? static_cast<double>(t.successes) / t.ran : 0.0},
                  {"steps", t.steps},
                  {"latency_ms", LatencySummary(t.latency)},
                  {"server_total_ms", LatencySummary(t.server)},
                  {"overhead_ms", LatencySummary(t.overhead)},
                  {"underruns", t.underruns},
                  {"underrun_ratio", t.steps ? static_cast<double>(t.underruns) / t.steps : 0.0},
                  {"reconnects", t.reconnects}};
  return {{"env", o.env},
          {"target", o.channel.target},
          {"model", model.name()},
          {"model_version", model.version()},
          {"model_source", model.source()},
          {"control_hz", fps},
          {"proposals", o.proposals},
          {"threshold", o.threshold},
          {"aggregate", o.aggregate},
          {"cem",
           {{"horizon", o.horizon}, {"samples", o.samples}, {"topk", o.topk}, {"iterations", o.iterations}}},
          {"episodes", std::move(episodes)},
          {"summary", std::move(summary)}};
}

}  // namespace

int RunRobot(const RobotRunOptions& o, const std::atomic<bool>& stop, std::ostream& out, std::ostream& err) {
  auto replicas = ConnectReplicas(o.channel);
  if (!replicas.ok()) return Fail(err, replicas.status().message(), 2);
  v1::ModelRef ref;
  ref.set_name(o.model.empty() ? "default" : o.model);
  ref.set_version(o.model_version);
  auto model = replicas->front()->DescribeModel(ref, o.channel.deadline);
  if (!model.ok()) return Fail(err, DescribeFailure(model.status(), o.channel.target));

  sim::EnvOptions env_options;
  env_options.image_size = o.size > 0 ? o.size : model->image_size();
  env_options.variant = o.variant;
  env_options.assets_dir = o.assets;
  auto env = sim::MakeEnv(o.env, env_options);
  if (!env.ok()) return Fail(err, absl::StrCat("--env: ", env.status().message()), 2);
  if ((*env)->action_dim() != model->action_dim() || (*env)->proprio_dim() != model->proprio_dim()) {
    return Fail(err,
                absl::StrCat("model '", model->name(), "' takes ", model->action_dim(), "-d actions and ",
                             model->proprio_dim(), "-d proprio; env '", o.env, "' has ", (*env)->action_dim(),
                             " and ", (*env)->proprio_dim()),
                2);
  }
  const double fps = o.fps > 0 ? o.fps : 1.0 / (*env)->control_dt();
  auto loop_options = LoopOptions(o, **env, *model, fps);
  if (!loop_options.ok()) return Fail(err, loop_options.status().message(), 2);

  // Proposal source.
  std::unique_ptr<ExpertProposalSource> expert;
  std::unique_ptr<GrpcProposalSource> remote;
  ProposalSource* proposals = nullptr;
  if (o.proposals == "expert") {
    sim::EnvOptions planning_options = env_options;
    planning_options.render = false;
    auto planning_env = sim::MakeEnv(o.env, planning_options);
    if (!planning_env.ok()) return Fail(err, planning_env.status().message());
    ExpertProposalOptions eo;
    eo.num_candidates = o.candidates;
    eo.noise = o.proposal_noise;
    eo.seed = o.seed;
    auto source = ExpertProposalSource::Create(**env, std::move(*planning_env), o.variant, eo);
    if (!source.ok()) return Fail(err, absl::StrCat("--proposals expert: ", source.status().message()), 2);
    expert = std::move(*source);
    proposals = expert.get();
  } else if (o.proposals == "grpc") {
    GrpcProposalOptions go;
    go.channel = o.proposer;
    go.num_candidates = o.candidates;
    auto source = GrpcProposalSource::Create(go);
    if (!source.ok()) return Fail(err, absl::StrCat("--proposer-*: ", source.status().message()), 2);
    remote = std::move(*source);
    proposals = remote.get();
  }

  std::ofstream action_log;
  if (!o.action_log.empty()) {
    action_log.open(o.action_log);
    if (!action_log) return Fail(err, absl::StrCat("--action-log: cannot write '", o.action_log, "'"), 2);
    action_log << "# episode\ttimestep\tsource\tchunk_observation\taction...\n";
  }

  std::ostream& human = o.json ? err : out;
  if (!o.quiet) {
    human << absl::StrFormat(
        "sparseplan-robot: %s at %.1f Hz against %s (model %s v%s, %s), %d episode(s) of %d steps, proposals "
        "%s\n",
        o.env, fps, o.channel.target, model->name(), model->version(), model->source(), o.episodes, o.steps,
        o.proposals == "none" ? "none (server CEM)" : o.proposals);
  }
  SteadyClock clock;
  std::vector<PlannerClient*> servers;
  for (auto& r : *replicas) servers.push_back(r.get());
  GrpcStreamTransport transport(servers, clock);
  const v1::PlanningSettings settings = SessionSettings(o);
  const RunContext context{.o = o,
                           .stop = stop,
                           .ref = ref,
                           .settings = settings,
                           .loop_options = *loop_options,
                           .image_size = env_options.image_size,
                           .fps = fps,
                           .env = **env,
                           .expert = expert.get(),
                           .proposals = proposals,
                           .clock = clock,
                           .transport = transport,
                           .action_log = action_log};
  json episodes = json::array();
  RunTotals t;
  for (int e = 0; e < o.episodes && !stop; ++e) {
    auto episode = RunEpisode(context, e, t, human);
    if (!episode.ok()) return Fail(err, episode.status().message());
    episodes.push_back(std::move(*episode));
  }
  if (o.json) {
    out << RunJson(o, *model, fps, std::move(episodes), t).dump(2) << "\n";
  } else if (!o.quiet) {
    human << absl::StrFormat(
        "summary: %d/%d successful at the end (%.0f%%), %d/%d reached the goal, action latency p50 %.1f ms "
        "p99 %.1f ms (server p50 %.1f ms, client + network p50 %.1f ms), underruns %d of %d steps, "
        "reconnects %d\n",
        t.successes, t.ran, t.ran ? 100.0 * t.successes / t.ran : 0.0, t.reached, t.ran,
        Percentile(t.latency, 50), Percentile(t.latency, 99), Percentile(t.server, 50),
        Percentile(t.overhead, 50), t.underruns, t.steps, t.reconnects);
  }
  return stop ? 130 : 0;
}

}  // namespace sparseplan::client
