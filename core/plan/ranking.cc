#include "core/plan/ranking.h"

#include <algorithm>
#include <numeric>

namespace sparseplan {

std::vector<int> StableArgsort(std::span<const float> costs) {
  std::vector<int> order(costs.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return costs[a] < costs[b]; });
  return order;
}

absl::StatusOr<RankResult> RankCandidates(const WorldModel& model, const RolloutContext& context,
                                          int num_candidates, int horizon, const float* candidates,
                                          RolloutScratch& scratch, ComputePool& pool) {
  RankResult result;
  result.costs.assign(std::max(num_candidates, 0), 0.0f);
  RolloutProblem problem{context, num_candidates, horizon, candidates, result.costs.data(), nullptr};
  if (absl::Status st = ValidateRolloutProblem(model, problem); !st.ok()) return st;
  RunRollouts(model, std::span<const RolloutProblem>(&problem, 1), scratch, pool, &result.stats);
  result.order = StableArgsort(result.costs);
  return result;
}

}  // namespace sparseplan
