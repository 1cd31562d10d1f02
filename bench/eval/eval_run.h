// EvalRun: what `sparseplan-eval run` does, as a library its main calls. Every (model, planner, drop ratio)
// cell is evaluated on the same start/goal pairs (episode e resets from MixSeed(seed, 2e) and draws its goal
// from MixSeed(seed, 2e+1)), episodes side by side on the cores, under the lockstep or the realtime clock.
// Progress lines (unless quiet), the settings and the results table go to stdout; with `out` set,
// results.json, results.md, success.png, time.png and the contact sheets are written there.
#ifndef SPARSEPLAN_BENCH_EVAL_EVAL_RUN_H_
#define SPARSEPLAN_BENCH_EVAL_EVAL_RUN_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "sim/policy.h"

namespace sparseplan::eval {

// Every knob of a run; the `run` subcommand's flags map one to one onto these fields (their defaults are
// the flags' defaults, the paper's protocol).
struct EvalRunOptions {
  std::string env = "pointmaze";      // pointmaze, wall, pusht or blockpush
  std::string variant;                // EnvOptions::variant ("": the env's default layout)
  std::vector<std::string> models;    // model bundle folders (at least one); each gives its own cells
  std::string planners = "model";     // comma list of model, sim-latent, sim-state
  std::string drop_ratios = "0,0.5";  // comma list of token drop ratios in [0, 1)
  std::string selector = "random";    // token selector (random, fixed, lhs, attention)
  int episodes = 50;                  // per cell
  int first_episode = 0;           // episodes first_episode .. first_episode + episodes - 1 (seeds by index)
  uint64_t seed = 99;              // evaluation seeds; training data uses its own (models/*/README.md)
  std::string clock = "lockstep";  // lockstep (the paper's protocol) or realtime (the control rate)
  int horizon = 5, samples = 100, topk = 10, iterations = 10;  // CEM: H, samples, elites, iterations
  float init_sigma = 1.0f;                                     // CEM's initial std in normalized action units
  int max_mpc_steps = 0;                                       // 0: the env's default
  std::string goal_source = "auto";                            // random, segment or auto (ParseGoalSource)
  bool reset_starts = false;       // start from the env's Reset state, not the reference evaluation's start
  bool no_queued_actions = false;  // realtime: plan from the observed frame, not after the queued actions
  int goal_segment_steps = 25;     // env steps of a segment goal
  sim::ExpertOptions goal_expert;  // the segments' expert: as in the datasets
  float alpha = -1.0f;             // proprio weight of the objective (< 0: the model's)
  double stop_cost = -1;           // < 0: MODEL/stop.json when present; 0: no stopping
  int workers = 0, threads = 0;    // episodes side by side (0: cores in lockstep, 1 in realtime), threads
                                   // per episode (0: cores / workers)
  std::string out;         // folder for results.json, results.md, the plots and contact sheets; "": none
  int contact_sheets = 0;  // contact sheets of the first N episodes of each cell (with `out`)
  bool quiet = false;      // no per-episode lines
};

// Runs the evaluation of `options` and blocks until every episode is done (workers x threads threads).
// Errors: InvalidArgument naming the flag for a value that cannot work (no model, an unknown clock or
// planner, a drop ratio outside [0, 1), models of different image sizes); the errors of the selector
// parser and the model loader, prefixed with --selector or --model; those of ValidateCemOptions,
// ParseGoalSource and sim::MakeEnv as they are; Aborted with the first failure of an episode (its env,
// its planner or the episode itself; the workers stop); WritePlots' errors. Options outside their flags'
// ranges are not checked here: the caller validates them.
absl::Status RunEvaluation(const EvalRunOptions& options);

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_EVAL_RUN_H_
