// sparseplan-eval: closed-loop evaluation of planners in the simulated envs, in process on the engine.
//
//   sparseplan-eval run --env pointmaze --model models/pointmaze --planner model,sim-latent,sim-state
//       --drop-ratios 0,0.5 --episodes 50 --out /tmp/eval
//   sparseplan-eval calibrate --env pointmaze --model models/pointmaze --data DATASET_DIR
//
// `run` evaluates every (model, planner, drop ratio) cell on the same start/goal pairs, episodes side by
// side on the cores, and writes results.json, results.md, success.png and time.png. The protocol defaults
// are the paper's (MPC-CEM, horizon 5, 100 samples, top 10, 10 iterations, all planned steps executed, at
// most 15 MPC steps for PointMaze and PushT, 10 for Wall and Block Pushing); goals are random states for
// PointMaze and Wall and the ends of 25-step segments of the dataset policy (the noisy scripted expert)
// for PushT and Block Pushing, as the reference code draws them (--goal-source). `calibrate` derives the
// stopping rule's threshold from training data and writes it to MODEL/stop.json.
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <thread>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "bench/eval/calibration.h"
#include "bench/eval/episode.h"
#include "bench/eval/model_planner.h"
#include "bench/eval/report.h"
#include "bench/eval/sim_planner.h"
#include "bench/eval/stopping_rule.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"
#include "nlohmann/json.hpp"
#include "sim/datagen.h"
#include "sim/env_registry.h"
#include "sim/policy.h"
#include "sim/random.h"

namespace sparseplan::eval {
namespace {

using nlohmann::json;

struct RunFlags {
  std::string env = "pointmaze";
  std::string variant;  // EnvOptions::variant ("": the env's default layout)
  std::vector<std::string> models;
  std::string planners = "model";
  std::string drop_ratios = "0,0.5";
  std::string selector = "random";
  int episodes = 50;
  int first_episode = 0;  // episodes first_episode .. first_episode + episodes - 1 (seeds by index)
  uint64_t seed = 99;  // evaluation seeds; training data uses its own (models/*/README.md)
  std::string clock = "lockstep";
  int horizon = 5, samples = 100, topk = 10, iterations = 10;
  float init_sigma = 1.0f;
  int max_mpc_steps = 0;  // 0: the env's default
  std::string goal_source = "auto";
  bool reset_starts = false;
  bool no_queued_actions = false;
  int goal_segment_steps = 25;
  sim::ExpertOptions goal_expert;  // the segments' expert: as in the datasets
  float alpha = -1.0f;
  double stop_cost = -1;  // < 0: MODEL/stop.json when present; 0: no stopping
  int workers = 0, threads = 0;
  std::string out;
  int contact_sheets = 0;
  bool quiet = false;
};

int Fail(const std::string& message) {
  std::cerr << "sparseplan-eval: " << message << "\n";
  return 2;
}

std::string CpuFlags() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("flags", 0) != 0) continue;
    std::istringstream words(line.substr(line.find(':') + 1));
    std::string w, out;
    while (words >> w) {
      if (w.find("avx") == 0 || w == "fma" || w.find("bf16") != std::string::npos || w == "amx_tile") {
        out += out.empty() ? w : " " + w;
      }
    }
    return out;
  }
  return "unknown";
}

int DefaultMaxMpcSteps(const std::string& env) { return env == "wall" || env == "blockpush" ? 10 : 15; }

double StopThresholdOf(const std::string& model_dir, double flag) {
  if (flag >= 0) return flag;
  std::ifstream in(model_dir + "/stop.json");
  if (!in) return 0;
  json j = json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.contains("threshold") || !j["threshold"].is_number()) return 0;
  return j["threshold"].get<double>();
}

std::string Label(const std::string& dir) {
  return std::filesystem::path(dir).lexically_normal().filename().string().empty()
             ? std::filesystem::path(dir).lexically_normal().parent_path().filename().string()
             : std::filesystem::path(dir).lexically_normal().filename().string();
}

int Run(const RunFlags& f) {
  if (f.models.empty()) return Fail("--model: at least one model folder is required");
  Clock clock;
  if (f.clock == "lockstep") clock = Clock::kLockstep;
  else if (f.clock == "realtime") clock = Clock::kRealtime;
  else return Fail("--clock: '" + f.clock + "' (expected lockstep or realtime)");
  auto selector = ParseSelectorKind(f.selector);
  if (!selector.ok()) return Fail(absl::StrCat("--selector: ", selector.status().message()));
  std::vector<double> drops;
  for (absl::string_view s : absl::StrSplit(f.drop_ratios, ',', absl::SkipEmpty())) {
    double d;
    if (!absl::SimpleAtod(s, &d) || !(d >= 0 && d < 1)) return Fail(absl::StrCat("--drop-ratios: '", s, "' not in [0, 1)"));
    drops.push_back(d);
  }
  std::vector<std::string> planners = absl::StrSplit(f.planners, ',', absl::SkipEmpty());
  for (const auto& p : planners) {
    if (p != "model" && p != "sim-state" && p != "sim-latent")
      return Fail("--planner: '" + p + "' (expected model, sim-state or sim-latent)");
  }
  CemOptions cem{f.horizon, f.samples, f.topk, f.iterations, f.init_sigma, f.seed};
  if (absl::Status st = ValidateCemOptions(cem); !st.ok()) return Fail(std::string(st.message()));
  const int max_mpc = f.max_mpc_steps > 0 ? f.max_mpc_steps : DefaultMaxMpcSteps(f.env);
  GoalSpec goal_spec;
  goal_spec.segment_steps = f.goal_segment_steps;
  goal_spec.policy = f.goal_expert;
  // The reference evaluation's segments begin at a random offset into a dataset trajectory (the datasets'
  // trajectories are sim::DatagenOptions::steps long); with --reset-starts they begin at the reset.
  if (!f.reset_starts) {
    goal_spec.start_offset_max =
        static_cast<int>(std::max<int64_t>(0, sim::DatagenOptions{}.steps - f.goal_segment_steps));
  }
  if (auto source = ParseGoalSource(f.goal_source, f.env); source.ok()) {
    goal_spec.source = *source;
  } else {
    return Fail(std::string(source.status().message()));
  }
  const int cores = ComputePool::DefaultThreads();
  const int workers = f.workers > 0 ? f.workers : (clock == Clock::kLockstep ? cores : 1);
  const int threads = f.threads > 0 ? f.threads : std::max(1, cores / workers);

  // Frames are rendered only where the evaluator or a planner asks for one (Env::Render), not every step.
  sim::EnvOptions env_options;
  env_options.render = false;
  env_options.variant = f.variant;
  std::vector<std::unique_ptr<WorldModel>> models;
  for (const auto& dir : f.models) {
    auto m = WorldModel::Load(dir);
    if (!m.ok()) return Fail(absl::StrCat("--model ", dir, ": ", m.status().message()));
    if (!models.empty() && (*m)->config().encoder.image_size != models[0]->config().encoder.image_size)
      return Fail("--model: all models must take the same image size");
    models.push_back(*std::move(m));
  }
  env_options.image_size = models[0]->config().encoder.image_size;
  if (auto probe = sim::MakeEnv(f.env, env_options); !probe.ok()) return Fail(std::string(probe.status().message()));

  // Cells: every model x planner x drop ratio that differs (sim-state once; a CLS model once).
  struct CellSpec {
    Cell cell;
    int model = 0;
  };
  std::vector<CellSpec> cells;
  bool have_state = false;
  for (size_t m = 0; m < models.size(); ++m) {
    for (const auto& p : planners) {
      if (p == "sim-state") {
        if (have_state) continue;
        have_state = true;
        cells.push_back({{Label(f.models[m]), p, 0.0, false, 0.0}, static_cast<int>(m)});
        continue;
      }
      const bool cls = models[m]->cls_tokens();
      if (cls && p == "sim-latent") continue;
      for (double d : drops) {
        cells.push_back({{Label(f.models[m]), p, cls ? 0.0 : d, cls, StopThresholdOf(f.models[m], f.stop_cost)},
                         static_cast<int>(m)});
        if (cls) break;
      }
    }
  }

  // "wall (random-door)": the env and, when one was asked for, its layout.
  const std::string env_label = f.variant.empty() ? f.env : absl::StrCat(f.env, " (", f.variant, ")");
  if (!f.quiet) {
    std::printf("sparseplan-eval: %s, %zu cell(s) x %d episodes, clock %s, %d worker(s) x %d thread(s); CPU: %s\n",
                env_label.c_str(), cells.size(), f.episodes, f.clock.c_str(), workers, threads, CpuFlags().c_str());
    std::printf("protocol: MPC-CEM horizon %d, %d samples, top %d, %d iterations, all planned steps executed, "
                "at most %d MPC steps; selector %s; seeds: reset MixSeed(%llu, 2e), goal MixSeed(%llu, 2e+1)\n",
                f.horizon, f.samples, f.topk, f.iterations, max_mpc, f.selector.c_str(),
                static_cast<unsigned long long>(f.seed), static_cast<unsigned long long>(f.seed));
  }

  std::vector<std::vector<EpisodeRecord>> records(cells.size(), std::vector<EpisodeRecord>(f.episodes));
  std::vector<std::vector<uint8_t>> sheet_goals;
  std::atomic<int64_t> next{0};
  std::atomic<int> done{0};
  std::mutex mu;
  std::string error;
  const int64_t jobs = static_cast<int64_t>(cells.size()) * f.episodes;
  auto worker = [&]() {
    auto env = sim::MakeEnv(f.env, env_options);
    if (!env.ok()) {
      std::lock_guard<std::mutex> lock(mu);
      error = std::string(env.status().message());
      return;
    }
    ComputePool pool(threads);
    std::map<int, std::unique_ptr<EpisodePlanner>> planners_by_cell;
    for (int64_t job; (job = next.fetch_add(1)) < jobs;) {
      {
        std::lock_guard<std::mutex> lock(mu);
        if (!error.empty()) return;
      }
      // Episode-major order: every cell sees episode e before any cell sees e + 1.
      const int c = static_cast<int>(job % static_cast<int64_t>(cells.size()));
      const int i = static_cast<int>(job / static_cast<int64_t>(cells.size()));  // slot in this run
      const int e = f.first_episode + i;                                          // episode index (seeds)
      const CellSpec& spec = cells[c];
      const WorldModel& model = *models[spec.model];
      auto& planner = planners_by_cell[c];
      if (!planner) {
        if (spec.cell.planner == "model") {
          MpcOptions mpc;
          mpc.cem = cem;
          mpc.drop_ratio = static_cast<float>(spec.cell.drop_ratio);
          mpc.selector = *selector;
          mpc.selector_seed = f.seed;
          auto p = ModelPlanner::Create(model, mpc, f.alpha, pool);
          if (!p.ok()) {
            std::lock_guard<std::mutex> lock(mu);
            error = std::string(p.status().message());
            return;
          }
          planner = *std::move(p);
        } else {
          auto copy = sim::MakeEnv(f.env, env_options);
          if (!copy.ok()) {
            std::lock_guard<std::mutex> lock(mu);
            error = std::string(copy.status().message());
            return;
          }
          SimPlannerOptions so;
          so.cost = spec.cell.planner == "sim-state" ? SimCost::kState : SimCost::kLatent;
          so.cem = cem;
          so.drop_ratio = static_cast<float>(spec.cell.drop_ratio);
          so.alpha = f.alpha;
          planner = std::make_unique<SimPlanner>(model, *std::move(copy), so, pool);
        }
      }
      EpisodeSpec es;
      es.reset_seed = sim::MixSeed(f.seed, 2 * static_cast<uint64_t>(e));
      es.goal_seed = sim::MixSeed(f.seed, 2 * static_cast<uint64_t>(e) + 1);
      es.frameskip = model.config().frameskip;
      es.max_mpc_steps = max_mpc;
      es.goal = goal_spec;
      es.reference_start = !f.reset_starts;
      es.queued_actions = !f.no_queued_actions;
      es.horizon = f.horizon;
      es.clock = clock;
      es.stop = StoppingRule(spec.cell.planner == "sim-state" ? 0.0 : spec.cell.stop_cost);
      es.record_frames = i < f.contact_sheets && !f.out.empty();
      auto r = RunEpisode(**env, *planner, es);
      if (!r.ok()) {
        std::lock_guard<std::mutex> lock(mu);
        error = absl::StrCat(spec.cell.label(), ", episode ", e, ": ", r.status().message());
        return;
      }
      if (es.record_frames) {
        // The goal frame, rendered again from the same seeds (the episode does not return it).
        std::vector<uint8_t> goal(static_cast<size_t>(env_options.image_size) * env_options.image_size * 3);
        if ((*env)->SetState(r->goal_state).ok() && (*env)->Render(goal).ok()) {
          std::string name = spec.cell.label();
          for (char& ch : name) if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
          (void)WriteContactSheet(absl::StrCat(f.out, "/episode-", name, "-", e, ".png"), goal, r->frames,
                                  env_options.image_size, 5);
        }
        r->frames.clear();
      }
      records[c][i] = {e, es.reset_seed, es.goal_seed, *std::move(r)};
      const int n = ++done;
      if (!f.quiet) {
        std::lock_guard<std::mutex> lock(mu);
        const EpisodeResult& x = records[c][i].result;
        std::printf("[%d/%lld] %s, episode %d: %s%s, final distance %.2f, %d MPC steps, %.3f s/step\n", n,
                    static_cast<long long>(jobs), spec.cell.label().c_str(), e, x.reached ? "reached" : "missed",
                    x.final_success ? ", final" : "", x.final_distance, x.mpc_steps,
                    x.plan_seconds.empty() ? 0.0 : x.plan_seconds.back());
        std::fflush(stdout);
      }
    }
  };
  if (!f.out.empty()) std::filesystem::create_directories(f.out);
  std::vector<std::thread> pool_threads;
  for (int w = 0; w < workers; ++w) pool_threads.emplace_back(worker);
  for (auto& t : pool_threads) t.join();
  if (!error.empty()) return Fail(error);

  std::vector<Cell> cell_list;
  std::vector<CellSummary> summaries;
  json cells_json = json::array();
  for (size_t c = 0; c < cells.size(); ++c) {
    cell_list.push_back(cells[c].cell);
    summaries.push_back(Summarize(records[c]));
    cells_json.push_back(CellJson(cells[c].cell, summaries.back(), records[c]));
  }
  const std::string table = MarkdownTable(cell_list, summaries, clock == Clock::kRealtime);
  const std::string goal_text =
      goal_spec.source == GoalSource::kSegment
          ? absl::StrCat("from ", goal_spec.segment_steps, "-step segments of the dataset policy, begun after 0..",
                         goal_spec.start_offset_max, " of its steps",
                         sim::DefaultPolicyKind(f.env) == "expert"
                             ? absl::StrCat(" (expert noise ", goal_spec.policy.action_noise, ", largest step ",
                                            goal_spec.policy.max_step, ")")
                             : "")
          : std::string("random states");
  const std::string settings = absl::StrFormat(
      "env %s; clock %s; MPC-CEM horizon %d, %d samples, top %d, %d iterations, all planned steps executed, at "
      "most %d MPC steps; selector %s; starts %s; goals %s; %d episodes per cell (reset seed MixSeed(%llu, 2e), "
      "goal seed MixSeed(%llu, 2e+1), e = %d..%d); %d worker(s) x %d thread(s); CPU flags: %s",
      env_label, f.clock, f.horizon, f.samples, f.topk, f.iterations, max_mpc, f.selector,
      f.reset_starts ? "Reset's" : "the reference evaluation's (Reset's where it has none)", goal_text, f.episodes,
      static_cast<unsigned long long>(f.seed), static_cast<unsigned long long>(f.seed), f.first_episode,
      f.first_episode + f.episodes - 1, workers,
      threads, CpuFlags());
  std::printf("\n%s\n%s", settings.c_str(), table.c_str());
  if (!f.out.empty()) {
    json out = {{"env", f.env},
                {"variant", f.variant},
                {"settings",
                 {{"clock", f.clock}, {"horizon", f.horizon}, {"samples", f.samples}, {"topk", f.topk},
                  {"iterations", f.iterations}, {"init_sigma", f.init_sigma}, {"max_mpc_steps", max_mpc},
                  {"goal_source", GoalSourceName(goal_spec.source)},
                  {"reset_starts", f.reset_starts},
                  {"goal_segment_steps", goal_spec.source == GoalSource::kSegment ? goal_spec.segment_steps : 0},
                  {"segment_start_offset_max",
                   goal_spec.source == GoalSource::kSegment ? goal_spec.start_offset_max : 0},
                  {"segment_expert_noise", goal_spec.policy.action_noise},
                  {"segment_expert_max_step", goal_spec.policy.max_step},
                  {"selector", f.selector},
                  {"episodes", f.episodes}, {"first_episode", f.first_episode}, {"seed", f.seed},
                  {"alpha", f.alpha}, {"workers", workers}, {"threads", threads}, {"cpu_flags", CpuFlags()},
                  {"models", f.models}}},
                {"cells", cells_json}};
    std::ofstream(f.out + "/results.json") << out.dump(1) << "\n";
    std::ofstream(f.out + "/results.md") << settings << "\n\n" << table;
    if (absl::Status st = WritePlots(f.out, cell_list, summaries); !st.ok()) return Fail(std::string(st.message()));
  }
  return 0;
}

int Calibrate(const CalibrationOptions& f) {
  auto out = CalibrateStopRule(f);
  if (!out.ok()) return Fail(std::string(out.status().message()));
  std::ofstream(f.model + "/stop.json") << out->dump(1) << "\n";
  std::printf("calibrated %s: threshold %.6g from %zu arrived / %zu away pairs -> %s/stop.json\n", f.model.c_str(),
              (*out)["threshold"].get<double>(), (*out)["arrived_pairs"].get<size_t>(),
              (*out)["away_pairs"].get<size_t>(), f.model.c_str());
  return 0;
}

}  // namespace
}  // namespace sparseplan::eval

int main(int argc, char** argv) {
  using sparseplan::eval::CalibrationOptions;
  using sparseplan::eval::RunFlags;
  CLI::App app{"sparseplan-eval: closed-loop planning evaluation in the simulated envs (in process)"};
  app.require_subcommand(1);
  RunFlags r;
  CLI::App* run = app.add_subcommand("run", "evaluate planners over episodes; JSON, Markdown and PNG results");
  run->add_option("--env", r.env, "pointmaze, wall, pusht or blockpush")->capture_default_str();
  run->add_option("--variant", r.variant,
                  "env layout (pointmaze: umaze, medium; wall: reference, random-door); empty: the default");
  run->add_option("--model", r.models, "model bundle folder (repeat to compare models)")->required();
  run->add_option("--planner", r.planners,
                  "comma list: model (learned predictor, ships), sim-latent (diagnostic B: simulator + learned "
                  "objective), sim-state (diagnostic A: simulator + true state distance)")
      ->capture_default_str();
  run->add_option("--drop-ratios", r.drop_ratios, "comma list of token drop ratios in [0, 1)")->capture_default_str();
  run->add_option("--selector", r.selector, "token selector (random, fixed, lhs, attention)")->capture_default_str();
  run->add_option("--episodes", r.episodes, "episodes per cell")->check(CLI::Range(1, 100000))->capture_default_str();
  run->add_option("--first-episode", r.first_episode,
                  "index of the first episode (seeds follow the index: a long evaluation can run in parts, "
                  "pooled by bench/eval/merge_results.py)")
      ->check(CLI::Range(0, 100000000))
      ->capture_default_str();
  run->add_option("--seed", r.seed, "evaluation seed (disjoint from the training data's)")->capture_default_str();
  run->add_option("--clock", r.clock, "lockstep (the paper's protocol) or realtime (robot at the control rate)")
      ->capture_default_str();
  run->add_option("--horizon", r.horizon, "CEM horizon H")->capture_default_str();
  run->add_option("--samples", r.samples, "CEM samples per iteration")->capture_default_str();
  run->add_option("--topk", r.topk, "CEM elites")->capture_default_str();
  run->add_option("--iterations", r.iterations, "CEM iterations")->capture_default_str();
  run->add_option("--init-sigma", r.init_sigma, "CEM's initial std in normalized action units")->capture_default_str();
  run->add_flag("--no-queued-actions", r.no_queued_actions,
               "realtime clock: plan from the observed frame as if the plan's first rows ran, instead of holding the "
               "queued actions the robot executes meanwhile as the plan's first rows (real-time chunking)");
  run->add_flag("--reset-starts", r.reset_starts,
                "start episodes from the env's Reset state (PointMaze: D4RL's cell centres at rest, as the "
                "datasets) instead of the reference evaluation's random start state (PointMaze: anywhere free, "
                "with a random velocity; PushT, Block Pushing: segment goals from the reset instead of from a "
                "random offset into the dataset policy's run)");
  run->add_option("--goal-source", r.goal_source,
                  "goals: random (a random state), segment (where the env's dataset policy takes the start in "
                  "--goal-segment-steps steps) or auto (segment for pusht/blockpush, random otherwise)")
      ->capture_default_str();
  run->add_option("--goal-segment-steps", r.goal_segment_steps, "env steps of a segment goal")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  run->add_option("--goal-expert-noise", r.goal_expert.action_noise,
                  "segment goals: the expert's action noise std (as its datasets: sparseplan-datagen --noise)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  run->add_option("--goal-expert-max-step", r.goal_expert.max_step,
                  "segment goals: the expert's largest target offset per step (sparseplan-datagen "
                  "--expert-max-step)")
      ->check(CLI::Range(1e-6, 100.0))
      ->capture_default_str();
  run->add_option("--max-mpc-steps", r.max_mpc_steps, "planning calls per episode (0: 15, or 10 for wall/blockpush)")
      ->capture_default_str();
  run->add_option("--alpha", r.alpha, "proprio weight of the objective (< 0: the model's)")->capture_default_str();
  run->add_option("--stop-cost", r.stop_cost, "stopping threshold on the observed frame's cost to the goal (< 0: MODEL/stop.json; 0: off)")
      ->capture_default_str();
  run->add_option("--workers", r.workers, "episodes side by side (0: one per core in lockstep, 1 in realtime)")
      ->capture_default_str();
  run->add_option("--threads", r.threads, "compute threads per episode (0: cores / workers)")->capture_default_str();
  run->add_option("--out", r.out, "folder for results.json, results.md, success.png, time.png");
  run->add_option("--contact-sheets", r.contact_sheets, "write a contact sheet of the first N episodes of each cell")
      ->capture_default_str();
  run->add_flag("--quiet", r.quiet, "no per-episode lines");
  CalibrationOptions c;
  CLI::App* cal = app.add_subcommand("calibrate", "derive the stopping threshold from training data -> MODEL/stop.json");
  cal->add_option("--env", c.env, "env of the dataset")->capture_default_str();
  cal->add_option("--model", c.model, "model bundle folder")->required();
  cal->add_option("--data", c.data, "training dataset folder (sparseplan-datagen)")->required();
  cal->add_option("--pairs", c.pairs, "frame pairs to score per round")->capture_default_str();
  cal->add_option("--min-near", c.min_near,
                  "more rounds of --pairs until this many near misses are among them (0: one round)")
      ->capture_default_str();
  cal->add_option("--max-pairs", c.max_pairs, "the most frame pairs drawn in all rounds")->capture_default_str();
  cal->add_option("--alpha", c.alpha, "proprio weight (< 0: the model's)")->capture_default_str();
  cal->add_option("--settle-steps", c.settle_steps,
                  "an arrived pair's state must still meet the goal after this many idle env steps")
      ->capture_default_str();
  cal->add_option("--max-false-stop", c.max_false_stop,
                  "allowed fraction of near misses (pairs not arrived but near the goal) below the threshold")
      ->capture_default_str();
  cal->add_option("--near-factor", c.near_factor,
                  "a near miss is within this many times the farthest arrived pair's distance")
      ->check(CLI::Range(1.0, 100.0))->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  if (*run) return sparseplan::eval::Run(r);
  return sparseplan::eval::Calibrate(c);
}
