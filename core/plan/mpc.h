// MpcPlanner: one robot's receding-horizon loop step: pick a token subset, run CEM on it, return
// the chunk to execute in raw action units. Sparse imagination draws a new subset each MPC step.
#ifndef SPARSEPLAN_CORE_PLAN_MPC_H_
#define SPARSEPLAN_CORE_PLAN_MPC_H_

#include <memory>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "core/imagine/selectors.h"
#include "core/plan/cem.h"

namespace sparseplan {

struct MpcOptions {
  CemOptions cem;           // per-step CEM settings; cem.seed is the base seed
  float drop_ratio = 0.5f;  // fraction of patch tokens dropped, in [0, 1); a
                            // CLS-token model ignores it (and the selector): S = T = 1
  SelectorKind selector = SelectorKind::kRandom;
  uint64_t selector_seed = 0;
  bool warm_start = false;  // start each CEM from the previous plan shifted by the executed steps
  int execute_steps = 0;    // planned steps returned for execution; 0 = all H (the paper's setting)
};

struct MpcStep {
  std::vector<float> actions;  // (execute_steps * fs, A) raw actions, in execution order
  std::vector<float> plan;     // (H, fs*A) normalized CEM mean
  TokenSubset subset;          // the tokens imagined ({0} of 1 for a CLS-token model)
  float best_cost = 0;         // lowest cost of the final CEM iteration
  RolloutStats stats;
};

// Not thread-safe: one per robot session. The model must outlive the planner.
class MpcPlanner {
 public:
  static absl::StatusOr<std::unique_ptr<MpcPlanner>> Create(const WorldModel& model,
                                                            const MpcOptions& options);

  // Plans from `context` (its subset is ignored: the selector provides it). cls_attention (P) is used by
  // the attention selector only. Each call uses a fresh CEM seed derived from cem.seed and the step count.
  // pinned: normalized actions the robot executes before this plan can (real-time chunking), held as the
  // plan's first values (CemSearch); at most H * fs * A.
  absl::StatusOr<MpcStep> Step(RolloutContext context, std::span<const float> cls_attention,
                               RolloutScratch& scratch, ComputePool& pool,
                               std::span<const float> pinned = {});

  // New episode: forget the warm-start plan and the fixed subset, restart the step counter.
  void ResetEpisode();

  const MpcOptions& options() const { return options_; }

 private:
  MpcPlanner(const WorldModel& model, const MpcOptions& options, int grid)
      : model_(model), options_(options), selector_(options.selector, grid, options.selector_seed) {}

  const WorldModel& model_;
  MpcOptions options_;
  TokenSelector selector_;
  std::vector<float> previous_plan_;
  uint64_t step_count_ = 0;
};

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_PLAN_MPC_H_
