#include "core/plan/mpc_search.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/model/embedders.h"

namespace sparseplan {

absl::StatusOr<TokenSubset> ChooseSubset(const WorldModel& model, TokenSelector& selector, float drop_ratio,
                                         std::span<const float> cls_attention) {
  if (model.cls_tokens()) return FullSubset(1);
  return selector.Select(drop_ratio, cls_attention);
}

std::vector<float> ShiftedPlan(std::span<const float> previous, int executed_steps, int horizon,
                               int step_dim) {
  const size_t plan = static_cast<size_t>(horizon) * step_dim;
  if (previous.size() != plan || executed_steps < 1 || executed_steps >= horizon) return {};
  std::vector<float> init(plan, 0.0f);
  std::copy(previous.begin() + static_cast<std::ptrdiff_t>(executed_steps) * step_dim, previous.end(),
            init.begin());
  return init;
}

uint64_t MpcStepSeed(uint64_t base_seed, uint64_t step) {
  return base_seed + 0x9E3779B97F4A7C15ull * (step + 1);
}

absl::StatusOr<std::unique_ptr<MpcSearch>> MpcSearch::Start(const WorldModel& model, TokenSelector& selector,
                                                            const MpcSearchInputs& inputs) {
  if (absl::Status st = ValidateCemOptions(inputs.cem); !st.ok()) return st;
  if (!(inputs.drop_ratio >= 0.0f && inputs.drop_ratio < 1.0f)) {
    return absl::InvalidArgumentError(absl::StrCat("drop_ratio: ", inputs.drop_ratio, " outside [0, 1)"));
  }
  const size_t plan = static_cast<size_t>(inputs.cem.horizon) * model.step_action_dim();
  if (!inputs.warm_start.empty() && inputs.warm_start.size() != plan) {
    return absl::InvalidArgumentError(
        absl::StrCat("warm_start: ", inputs.warm_start.size(), " values, expected ", plan));
  }
  if (inputs.pinned.size() > plan) {
    return absl::InvalidArgumentError(
        absl::StrCat("pinned: ", inputs.pinned.size(), " values, the plan has ", plan));
  }
  auto subset = ChooseSubset(model, selector, inputs.drop_ratio, inputs.cls_attention);
  if (!subset.ok()) return subset.status();
  std::unique_ptr<MpcSearch> search(new MpcSearch(model, *std::move(subset), inputs));
  if (absl::Status st = ValidateRolloutProblem(model, search->problem_); !st.ok()) return st;
  return search;
}

MpcSearch::MpcSearch(const WorldModel& model, TokenSubset subset, const MpcSearchInputs& inputs)
    : model_(model),
      subset_(std::move(subset)),
      search_(inputs.cem, model.step_action_dim(), model.normalized_action_low(),
              model.normalized_action_high(), inputs.warm_start, inputs.pinned),
      costs_(inputs.cem.samples) {
  problem_.context = inputs.context;
  problem_.context.subset = subset_.indices;
  problem_.num_candidates = inputs.cem.samples;
  problem_.horizon = inputs.cem.horizon;
  problem_.candidates = search_.candidates().data();  // CemSearch resamples in place: the pointer holds
  problem_.costs = costs_.data();
}

void MpcSearch::Update() { search_.Update(costs_); }

std::vector<float> MpcSearch::RawActions(int64_t rows) const {
  const int A = model_.config().action.dim;
  std::vector<float> raw(static_cast<size_t>(rows) * A);
  DenormalizeVectors(model_.config().action, search_.mean().data(), static_cast<int64_t>(raw.size()),
                     raw.data());
  return raw;
}

}  // namespace sparseplan
