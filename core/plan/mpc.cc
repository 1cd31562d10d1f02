#include "core/plan/mpc.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/plan/mpc_search.h"

namespace sparseplan {

absl::StatusOr<std::unique_ptr<MpcPlanner>> MpcPlanner::Create(const WorldModel& model,
                                                               const MpcOptions& options) {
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
                                         RolloutScratch& scratch, ComputePool& pool,
                                         std::span<const float> pinned) {
  const int H = options_.cem.horizon;
  const int execute = options_.execute_steps == 0 ? H : options_.execute_steps;
  const std::vector<float> warm = options_.warm_start
                                      ? ShiftedPlan(previous_plan_, execute, H, model_.step_action_dim())
                                      : std::vector<float>{};
  MpcSearchInputs inputs;
  inputs.context = context;
  inputs.cem = options_.cem;
  inputs.cem.seed = MpcStepSeed(options_.cem.seed, step_count_);
  inputs.drop_ratio = options_.drop_ratio;
  inputs.cls_attention = cls_attention;
  inputs.warm_start = warm;
  inputs.pinned = pinned;
  auto search = MpcSearch::Start(model_, selector_, inputs);
  if (!search.ok()) return search.status();
  MpcSearch& s = **search;
  while (!s.done()) {
    RunRollouts(model_, std::span<const RolloutProblem>(&s.problem(), 1), scratch, pool, s.mutable_stats());
    s.Update();
  }
  ++step_count_;
  MpcStep step;
  previous_plan_ = s.plan();
  step.plan = s.plan();
  step.best_cost = s.best_costs().back();
  step.stats = s.stats();
  step.subset = s.subset();
  step.actions = s.RawActions(static_cast<int64_t>(execute) * model_.config().frameskip);
  return step;
}

}  // namespace sparseplan
