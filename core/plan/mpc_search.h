// MpcSearch: one MPC step as a state machine, so that a batcher can interleave the steps of many
// robots (like CemSearch, which it drives). It owns everything an MPC step decides besides the
// rollouts themselves: the token subset (the selector's, or the one token of a CLS-token model), the
// warm start, the CEM loop and the denormalized chunk. MpcPlanner (in process) and the server's
// planner (through its batcher) both run it, so what a user tests in process is what the server runs:
//
//   auto s = MpcSearch::Start(model, selector, inputs);
//   while (!(*s)->done()) { RunRollouts(model, {&(*s)->problem(), 1}, ...); (*s)->Update(); }
//   (*s)->plan(), (*s)->RawActions(rows)
#ifndef SPARSEPLAN_CORE_PLAN_MPC_SEARCH_H_
#define SPARSEPLAN_CORE_PLAN_MPC_SEARCH_H_

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "core/imagine/selectors.h"
#include "core/model/rollout.h"
#include "core/plan/cem.h"

namespace sparseplan {

// The token subset one planning step imagines: selector.Select(drop_ratio, cls_attention), or {0} of 1
// for a CLS-token model (one token per frame: nothing to drop, the selector is not consulted and its
// state does not advance).
absl::StatusOr<TokenSubset> ChooseSubset(const WorldModel& model, TokenSelector& selector, float drop_ratio,
                                         std::span<const float> cls_attention);

// The warm start of a plan made `executed_steps` planned steps after `previous` (H * step_dim values,
// normalized): `previous` shifted left by that many steps, the tail at zero (the prior mean). Empty (a
// cold start, which CEM also starts at zero) when `previous` is empty or executed_steps is outside 1..H-1.
std::vector<float> ShiftedPlan(std::span<const float> previous, int executed_steps, int horizon,
                               int step_dim);

// The CEM seed of an episode's or session's step `step` (0, 1, ...): a fresh stream per step from one
// base seed, the same for MpcPlanner and the server's Stream sessions.
uint64_t MpcStepSeed(uint64_t base_seed, uint64_t step);

// What one MPC step plans from. The spans must outlive the MpcSearch.
struct MpcSearchInputs {
  RolloutContext context;                // its subset is ignored: the search chooses it
  CemOptions cem;                        // this step's settings and seed
  float drop_ratio = 0.5f;               // in [0, 1); ignored by a CLS-token model
  std::span<const float> cls_attention;  // (P) of the newest frame, for the attention selector
  std::span<const float> warm_start;     // (H * step_dim) initial CEM mean, or empty for zeros
  std::span<const float> pinned;         // at most H * step_dim normalized values held fixed (CemSearch)
};

// Not thread-safe: one per planning step. The model and the inputs' buffers must outlive it.
class MpcSearch {
 public:
  // Chooses the subset and checks the whole step (CEM options, warm start and pinned sizes, the rollout
  // problem): InvalidArgument naming the field. Nothing has run when it returns.
  static absl::StatusOr<std::unique_ptr<MpcSearch>> Start(const WorldModel& model, TokenSelector& selector,
                                                          const MpcSearchInputs& inputs);
  MpcSearch(const MpcSearch&) = delete;
  MpcSearch& operator=(const MpcSearch&) = delete;

  const TokenSubset& subset() const { return subset_; }
  const CemOptions& cem() const { return search_.options(); }
  // True after the last iteration, or after Stop().
  bool done() const { return stopped_ || search_.done(); }
  // The current iteration's rollouts: K = cem.samples candidates over H steps on the chosen subset; their
  // costs land in this search. Valid until the next Update. REQUIRES: !done().
  const RolloutProblem& problem() const { return problem_; }
  // Consumes the costs of problem() and samples the next iteration. REQUIRES: !done().
  void Update();
  // Ends the search before its last iteration (an anytime answer): the plan is the current mean.
  void Stop() { stopped_ = true; }
  // Iterations whose costs were consumed.
  int iterations_run() const { return search_.iteration(); }

  // (H, step_dim) normalized CEM mean: the plan.
  const std::vector<float>& plan() const { return search_.mean(); }
  // Lowest cost of each finished iteration.
  const std::vector<float>& best_costs() const { return search_.best_costs(); }
  // The costs (K, one per sample, in sample order) of the last iteration, the one Update consumed last.
  // REQUIRES: done() (before, the next iteration's rollouts write into the same buffer).
  const std::vector<float>& last_costs() const { return costs_; }
  // Counters of the rollouts run for this search, when its driver passes mutable_stats() to RunRollouts.
  const RolloutStats& stats() const { return stats_; }
  RolloutStats* mutable_stats() { return &stats_; }
  // The plan's first `rows` raw actions (rows * A), denormalized. REQUIRES: rows <= H * frameskip.
  std::vector<float> RawActions(int64_t rows) const;

 private:
  MpcSearch(const WorldModel& model, TokenSubset subset, const MpcSearchInputs& inputs);

  const WorldModel& model_;
  TokenSubset subset_;
  CemSearch search_;
  std::vector<float> costs_;  // (K) the current iteration's, written by the rollouts of problem()
  RolloutProblem problem_;
  RolloutStats stats_;
  bool stopped_ = false;
};

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_PLAN_MPC_SEARCH_H_
