// Candidate ranking: policy-guided planning scores K given chunks (e.g. sampled from a VLA).
#ifndef SPARSEPLAN_CORE_PLAN_RANKING_H_
#define SPARSEPLAN_CORE_PLAN_RANKING_H_

#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "core/model/rollout.h"

namespace sparseplan {

struct RankResult {
  std::vector<float> costs;  // (K) in input order
  std::vector<int> order;    // candidate indices, lowest cost first (ties: lower index first)
  RolloutStats stats;
};

// Indices sorting costs ascending, stable.
std::vector<int> StableArgsort(std::span<const float> costs);

// Imagines each normalized candidate (K, H, fs*A) from `context` and ranks them.
// InvalidArgument (naming the field) for bad shapes or non-finite values.
absl::StatusOr<RankResult> RankCandidates(const WorldModel& model, const RolloutContext& context,
                                          int num_candidates, int horizon, const float* candidates,
                                          RolloutScratch& scratch, ComputePool& pool);

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_PLAN_RANKING_H_
