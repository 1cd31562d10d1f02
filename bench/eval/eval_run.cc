#include "bench/eval/eval_run.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "bench/eval/episode.h"
#include "bench/eval/goal_source.h"
#include "bench/eval/model_planner.h"
#include "bench/eval/report.h"
#include "bench/eval/sim_planner.h"
#include "bench/eval/stopping_rule.h"
#include "core/imagine/selectors.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"
#include "core/plan/cem.h"
#include "nlohmann/json.hpp"
#include "sim/datagen.h"
#include "sim/env_registry.h"
#include "sim/policy.h"
#include "sim/random.h"

namespace sparseplan::eval {
namespace {

using nlohmann::json;

// `status` with `prefix` before its message (the flag it came from), its code kept.
absl::Status Prefixed(absl::string_view prefix, const absl::Status& status) {
  return absl::Status(status.code(), absl::StrCat(prefix, status.message()));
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

}  // namespace

absl::Status RunEvaluation(const EvalRunOptions& f) {
  if (f.models.empty()) return absl::InvalidArgumentError("--model: at least one model folder is required");
  Clock clock;
  if (f.clock == "lockstep")
    clock = Clock::kLockstep;
  else if (f.clock == "realtime")
    clock = Clock::kRealtime;
  else
    return absl::InvalidArgumentError("--clock: '" + f.clock + "' (expected lockstep or realtime)");
  auto selector = ParseSelectorKind(f.selector);
  if (!selector.ok()) return Prefixed("--selector: ", selector.status());
  std::vector<double> drops;
  for (absl::string_view s : absl::StrSplit(f.drop_ratios, ',', absl::SkipEmpty())) {
    double d;
    if (!absl::SimpleAtod(s, &d) || !(d >= 0 && d < 1))
      return absl::InvalidArgumentError(absl::StrCat("--drop-ratios: '", s, "' not in [0, 1)"));
    drops.push_back(d);
  }
  std::vector<std::string> planners = absl::StrSplit(f.planners, ',', absl::SkipEmpty());
  for (const auto& p : planners) {
    if (p != "model" && p != "sim-state" && p != "sim-latent")
      return absl::InvalidArgumentError("--planner: '" + p + "' (expected model, sim-state or sim-latent)");
  }
  CemOptions cem{f.horizon, f.samples, f.topk, f.iterations, f.init_sigma, f.seed};
  if (absl::Status st = ValidateCemOptions(cem); !st.ok()) return st;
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
    return source.status();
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
    if (!m.ok()) return Prefixed(absl::StrCat("--model ", dir, ": "), m.status());
    if (!models.empty() && (*m)->config().encoder.image_size != models[0]->config().encoder.image_size)
      return absl::InvalidArgumentError("--model: all models must take the same image size");
    models.push_back(*std::move(m));
  }
  env_options.image_size = models[0]->config().encoder.image_size;
  if (auto probe = sim::MakeEnv(f.env, env_options); !probe.ok()) return probe.status();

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
        cells.push_back(
            {{Label(f.models[m]), p, cls ? 0.0 : d, cls, StopThresholdOf(f.models[m], f.stop_cost)},
             static_cast<int>(m)});
        if (cls) break;
      }
    }
  }

  // "wall (random-door)": the env and, when one was asked for, its layout.
  const std::string env_label = f.variant.empty() ? f.env : absl::StrCat(f.env, " (", f.variant, ")");
  if (!f.quiet) {
    std::printf(
        "sparseplan-eval: %s, %zu cell(s) x %d episodes, clock %s, %d worker(s) x %d thread(s); CPU: %s\n",
        env_label.c_str(), cells.size(), f.episodes, f.clock.c_str(), workers, threads, CpuFlags().c_str());
    std::printf(
        "protocol: MPC-CEM horizon %d, %d samples, top %d, %d iterations, all planned steps executed, "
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
      const int e = f.first_episode + i;                                         // episode index (seeds)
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
          for (char& ch : name)
            if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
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
                    static_cast<long long>(jobs), spec.cell.label().c_str(), e,
                    x.reached ? "reached" : "missed", x.final_success ? ", final" : "", x.final_distance,
                    x.mpc_steps, x.plan_seconds.empty() ? 0.0 : x.plan_seconds.back());
        std::fflush(stdout);
      }
    }
  };
  if (!f.out.empty()) std::filesystem::create_directories(f.out);
  std::vector<std::thread> pool_threads;
  for (int w = 0; w < workers; ++w) pool_threads.emplace_back(worker);
  for (auto& t : pool_threads) t.join();
  if (!error.empty()) return absl::AbortedError(error);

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
          ? absl::StrCat("from ", goal_spec.segment_steps,
                         "-step segments of the dataset policy, begun after 0..", goal_spec.start_offset_max,
                         " of its steps",
                         sim::DefaultPolicyKind(f.env) == "expert"
                             ? absl::StrCat(" (expert noise ", goal_spec.policy.action_noise,
                                            ", largest step ", goal_spec.policy.max_step, ")")
                             : "")
          : std::string("random states");
  const std::string settings = absl::StrFormat(
      "env %s; clock %s; MPC-CEM horizon %d, %d samples, top %d, %d iterations, all planned steps executed, "
      "at "
      "most %d MPC steps; selector %s; starts %s; goals %s; %d episodes per cell (reset seed MixSeed(%llu, "
      "2e), "
      "goal seed MixSeed(%llu, 2e+1), e = %d..%d); %d worker(s) x %d thread(s); CPU flags: %s",
      env_label, f.clock, f.horizon, f.samples, f.topk, f.iterations, max_mpc, f.selector,
      f.reset_starts ? "Reset's" : "the reference evaluation's (Reset's where it has none)", goal_text,
      f.episodes, static_cast<unsigned long long>(f.seed), static_cast<unsigned long long>(f.seed),
      f.first_episode, f.first_episode + f.episodes - 1, workers, threads, CpuFlags());
  std::printf("\n%s\n%s", settings.c_str(), table.c_str());
  if (!f.out.empty()) {
    json out = {
        {"env", f.env},
        {"variant", f.variant},
        {"settings",
         {{"clock", f.clock},
          {"horizon", f.horizon},
          {"samples", f.samples},
          {"topk", f.topk},
          {"iterations", f.iterations},
          {"init_sigma", f.init_sigma},
          {"max_mpc_steps", max_mpc},
          {"goal_source", GoalSourceName(goal_spec.source)},
          {"reset_starts", f.reset_starts},
          {"goal_segment_steps", goal_spec.source == GoalSource::kSegment ? goal_spec.segment_steps : 0},
          {"segment_start_offset_max",
           goal_spec.source == GoalSource::kSegment ? goal_spec.start_offset_max : 0},
          {"segment_expert_noise", goal_spec.policy.action_noise},
          {"segment_expert_max_step", goal_spec.policy.max_step},
          {"selector", f.selector},
          {"episodes", f.episodes},
          {"first_episode", f.first_episode},
          {"seed", f.seed},
          {"alpha", f.alpha},
          {"workers", workers},
          {"threads", threads},
          {"cpu_flags", CpuFlags()},
          {"models", f.models}}},
        {"cells", cells_json}};
    std::ofstream(f.out + "/results.json") << out.dump(1) << "\n";
    std::ofstream(f.out + "/results.md") << settings << "\n\n" << table;
    if (absl::Status st = WritePlots(f.out, cell_list, summaries); !st.ok()) return st;
  }
  return absl::OkStatus();
}

}  // namespace sparseplan::eval
