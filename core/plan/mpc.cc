#include "core/plan/mpc.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/model/embedders.h"

namespace sparseplan {

absl::StatusOr<std::unique_ptr<MpcPlanner>> MpcPlanner::Create(const WorldModel& model, const MpcOptions& options) {
  if (absl::Status st = ValidateCemOptions(options.cem); !st.ok()) return st;
  if (!(options.drop_ratio >= 0.0f && options.drop_ratio < 1.0f)) {
    return absl::InvalidArgumentError(absl::StrCat("drop_ratio: ", options.drop_ratio, " outside [0, 1)"));
  }
  if (options.execute_steps < 0 || options.execute_steps > options.cem.horizon) {
    return absl::InvalidArgumentError(
        absl::StrCat("execute_steps: ", options.execute_steps, " outside 0..", options.cem.horizon));
  }
  return std::unique_ptr<MpcPlanner>(new MpcPlanner(model, options, model.config().encoder.grid()));
}

void MpcPlanner::ResetEpisode() {
  selector_.ResetEpisode();
  previous_plan_.clear();
  step_count_ = 0;
}

absl::StatusOr<MpcStep> MpcPlanner::Step(RolloutContext context, std::span<const float> cls_attention,
                                         RolloutScratch& scratch, ComputePool& pool, std::span<const float> pinned) {
  MpcStep step;
  if (model_.cls_tokens()) {
    // A CLS-token model has one token per frame: nothing to drop, the selector is not consulted.
    step.subset = FullSubset(1);
  } else {
    auto subset = selector_.Select(options_.drop_ratio, cls_attention);
    if (!subset.ok()) return subset.status();
    step.subset = std::move(*subset);
  }
  context.subset = step.subset.indices;

  const int H = options_.cem.horizon, Da = model_.step_action_dim();
  const int execute = options_.execute_steps == 0 ? H : options_.execute_steps;
  std::vector<float> init;
  if (options_.warm_start && !previous_plan_.empty()) {
    // Shift the previous plan by the executed steps; the tail restarts at zero (the prior mean).
    init.assign(static_cast<size_t>(H) * Da, 0.0f);
    std::copy(previous_plan_.begin() + static_cast<size_t>(execute) * Da, previous_plan_.end(), init.begin());
  }
  CemOptions cem = options_.cem;
  cem.seed = options_.cem.seed + 0x9E3779B97F4A7C15ull * (step_count_ + 1);
  auto result = CemPlan(model_, context, cem, scratch, pool, init, pinned);
  if (!result.ok()) return result.status();
  ++step_count_;
  previous_plan_ = result->mean;
  step.plan = std::move(result->mean);
  step.best_cost = result->best_costs.back();
  step.stats = result->stats;
  step.actions.resize(static_cast<size_t>(execute) * Da);
  DenormalizeVectors(model_.config().action, step.plan.data(), static_cast<int64_t>(execute) * Da,
                     step.actions.data());
  return step;
}

}  // namespace sparseplan
