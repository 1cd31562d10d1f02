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
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"
#include "bench/eval/calibration.h"
#include "bench/eval/eval_run.h"
#include "cli/command_line.h"
#include "nlohmann/json.hpp"

namespace sparseplan::eval {
namespace {

int Fail(const std::string& message) {
  std::cerr << "sparseplan-eval: " << message << "\n";
  return 2;
}

int Calibrate(const CalibrationOptions& f) {
  auto out = CalibrateStopRule(f);
  if (!out.ok()) return Fail(std::string(out.status().message()));
  std::ofstream(f.model + "/stop.json") << out->dump(1) << "\n";
  std::printf("calibrated %s: threshold %.6g from %zu arrived / %zu away pairs -> %s/stop.json\n",
              f.model.c_str(), (*out)["threshold"].get<double>(), (*out)["arrived_pairs"].get<size_t>(),
              (*out)["away_pairs"].get<size_t>(), f.model.c_str());
  return 0;
}

}  // namespace
}  // namespace sparseplan::eval

int main(int argc, char** argv) {
  using sparseplan::eval::CalibrationOptions;
  using sparseplan::eval::EvalRunOptions;
  CLI::App app{"sparseplan-eval: closed-loop planning evaluation in the simulated envs (in process)"};
  app.require_subcommand(1);
  EvalRunOptions r;
  CLI::App* run =
      app.add_subcommand("run", "evaluate planners over episodes; JSON, Markdown and PNG results");
  run->add_option("--env", r.env, "pointmaze, wall, pusht or blockpush")->capture_default_str();
  run->add_option("--variant", r.variant,
                  "env layout (pointmaze: umaze, medium; wall: reference, random-door); empty: the default");
  run->add_option("--model", r.models, "model bundle folder (repeat to compare models)")->required();
  run->add_option(
         "--planner", r.planners,
         "comma list: model (learned predictor, ships), sim-latent (diagnostic B: simulator + learned "
         "objective), sim-state (diagnostic A: simulator + true state distance)")
      ->capture_default_str();
  run->add_option("--drop-ratios", r.drop_ratios, "comma list of token drop ratios in [0, 1)")
      ->capture_default_str();
  run->add_option("--selector", r.selector, "token selector (random, fixed, lhs, attention)")
      ->capture_default_str();
  run->add_option("--episodes", r.episodes, "episodes per cell")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  run->add_option("--first-episode", r.first_episode,
                  "index of the first episode (seeds follow the index: a long evaluation can run in parts, "
                  "pooled by bench/eval/merge_results.py)")
      ->check(CLI::Range(0, 100000000))
      ->capture_default_str();
  run->add_option("--seed", r.seed, "evaluation seed (disjoint from the training data's)")
      ->capture_default_str();
  run->add_option("--clock", r.clock,
                  "lockstep (the paper's protocol) or realtime (robot at the control rate)")
      ->capture_default_str();
  run->add_option("--horizon", r.horizon, "CEM horizon H")->capture_default_str();
  run->add_option("--samples", r.samples, "CEM samples per iteration")->capture_default_str();
  run->add_option("--topk", r.topk, "CEM elites")->capture_default_str();
  run->add_option("--iterations", r.iterations, "CEM iterations")->capture_default_str();
  run->add_option("--init-sigma", r.init_sigma, "CEM's initial std in normalized action units")
      ->capture_default_str();
  run->add_flag(
      "--no-queued-actions", r.no_queued_actions,
      "realtime clock: plan from the observed frame as if the plan's first rows ran, instead of holding the "
      "queued actions the robot executes meanwhile as the plan's first rows (real-time chunking)");
  run->add_flag(
      "--reset-starts", r.reset_starts,
      "start episodes from the env's Reset state (PointMaze: D4RL's cell centres at rest, as the "
      "datasets) instead of the reference evaluation's random start state (PointMaze: anywhere free, "
      "with a random velocity; PushT, Block Pushing: segment goals from the reset instead of from a "
      "random offset into the dataset policy's run)");
  run->add_option(
         "--goal-source", r.goal_source,
         "goals: random (a random state), segment (where the env's dataset policy takes the start in "
         "--goal-segment-steps steps) or auto (segment for pusht/blockpush, random otherwise)")
      ->capture_default_str();
  run->add_option("--goal-segment-steps", r.goal_segment_steps, "env steps of a segment goal")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  run->add_option(
         "--goal-expert-noise", r.goal_expert.action_noise,
         "segment goals: the expert's action noise std (as its datasets: sparseplan-datagen --noise)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  run->add_option("--goal-expert-max-step", r.goal_expert.max_step,
                  "segment goals: the expert's largest target offset per step (sparseplan-datagen "
                  "--expert-max-step)")
      ->check(CLI::Range(1e-6, 100.0))
      ->capture_default_str();
  run->add_option("--max-mpc-steps", r.max_mpc_steps,
                  "planning calls per episode (0: 15, or 10 for wall/blockpush)")
      ->capture_default_str();
  run->add_option("--alpha", r.alpha, "proprio weight of the objective (< 0: the model's)")
      ->capture_default_str();
  run->add_option(
         "--stop-cost", r.stop_cost,
         "stopping threshold on the observed frame's cost to the goal (< 0: MODEL/stop.json; 0: off)")
      ->capture_default_str();
  run->add_option("--workers", r.workers,
                  "episodes side by side (0: one per core in lockstep, 1 in realtime)")
      ->capture_default_str();
  run->add_option("--threads", r.threads, "compute threads per episode (0: cores / workers)")
      ->capture_default_str();
  run->add_option("--out", r.out, "folder for results.json, results.md, success.png, time.png");
  run->add_option("--contact-sheets", r.contact_sheets,
                  "write a contact sheet of the first N episodes of each cell")
      ->capture_default_str();
  run->add_flag("--quiet", r.quiet, "no per-episode lines");
  CalibrationOptions c;
  CLI::App* cal =
      app.add_subcommand("calibrate", "derive the stopping threshold from training data -> MODEL/stop.json");
  cal->add_option("--env", c.env, "env of the dataset")->capture_default_str();
  cal->add_option("--model", c.model, "model bundle folder")->required();
  cal->add_option("--data", c.data, "training dataset folder (sparseplan-datagen)")->required();
  cal->add_option("--pairs", c.pairs, "frame pairs to score per round")->capture_default_str();
  cal->add_option("--min-near", c.min_near,
                  "more rounds of --pairs until this many near misses are among them (0: one round)")
      ->capture_default_str();
  cal->add_option("--max-pairs", c.max_pairs, "the most frame pairs drawn in all rounds")
      ->capture_default_str();
  cal->add_option("--alpha", c.alpha, "proprio weight (< 0: the model's)")->capture_default_str();
  cal->add_option("--settle-steps", c.settle_steps,
                  "an arrived pair's state must still meet the goal after this many idle env steps")
      ->capture_default_str();
  cal->add_option("--max-false-stop", c.max_false_stop,
                  "allowed fraction of near misses (pairs not arrived but near the goal) below the threshold")
      ->capture_default_str();
  cal->add_option("--near-factor", c.near_factor,
                  "a near miss is within this many times the farthest arrived pair's distance")
      ->check(CLI::Range(1.0, 100.0))
      ->capture_default_str();
  if (auto exit_status = sparseplan::cli::ParseCommandLine(app, argc, argv, "sparseplan-eval"))
    return *exit_status;
  if (*run) {
    const absl::Status st = sparseplan::eval::RunEvaluation(r);
    return st.ok() ? 0 : sparseplan::eval::Fail(std::string(st.message()));
  }
  return sparseplan::eval::Calibrate(c);
}
