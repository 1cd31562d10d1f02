#include "core/plan/cem.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/plan/ranking.h"

namespace sparseplan {

absl::Status ValidateCemOptions(const CemOptions& o) {
  auto range = [](const char* field, int v, int lo, int hi) -> absl::Status {
    if (v < lo || v > hi)
      return absl::InvalidArgumentError(absl::StrCat(field, ": ", v, " outside ", lo, "..", hi));
    return absl::OkStatus();
  };
  if (auto st = range("cem.horizon", o.horizon, 1, kMaxHorizon); !st.ok()) return st;
  if (auto st = range("cem.samples", o.samples, 2, 4096); !st.ok()) return st;
  if (auto st = range("cem.topk", o.topk, 1, o.samples); !st.ok()) return st;
  if (auto st = range("cem.iterations", o.iterations, 1, 100); !st.ok()) return st;
  if (!(o.init_sigma > 0.0f && o.init_sigma <= 100.0f)) {
    return absl::InvalidArgumentError(absl::StrCat("cem.init_sigma: ", o.init_sigma, " outside (0, 100]"));
  }
  return absl::OkStatus();
}

CemSearch::CemSearch(const CemOptions& options, int step_dim, std::span<const float> low,
                     std::span<const float> high, std::span<const float> init_mean,
                     std::span<const float> pinned)
    : options_(options),
      step_dim_(step_dim),
      low_(low.begin(), low.end()),
      high_(high.begin(), high.end()),
      pinned_(pinned.begin(), pinned.end()),
      rng_(options.seed) {
  const size_t plan = static_cast<size_t>(options.horizon) * step_dim;
  mean_.assign(plan, 0.0f);
  if (init_mean.size() == plan) mean_.assign(init_mean.begin(), init_mean.end());
  sigma_.assign(plan, options.init_sigma);
  pinned_.resize(std::min(pinned_.size(), plan));
  std::copy(pinned_.begin(), pinned_.end(), mean_.begin());
  std::fill(sigma_.begin(), sigma_.begin() + static_cast<std::ptrdiff_t>(pinned_.size()), 0.0f);
  candidates_.resize(static_cast<size_t>(options.samples) * plan);
  Sample();
}

void CemSearch::Sample() {
  const size_t plan = mean_.size();
  for (size_t i = 0; i < plan; ++i)
    candidates_[i] = std::clamp(mean_[i], low_[i % step_dim_], high_[i % step_dim_]);
  for (int k = 1; k < options_.samples; ++k) {
    float* c = candidates_.data() + static_cast<size_t>(k) * plan;
    for (size_t i = 0; i < plan; ++i) {
      const float v =
          static_cast<float>(static_cast<double>(mean_[i]) + static_cast<double>(sigma_[i]) * rng_.Normal());
      c[i] = std::clamp(v, low_[i % step_dim_], high_[i % step_dim_]);
    }
  }
  for (int k = 0; k < options_.samples; ++k) {
    std::copy(pinned_.begin(), pinned_.end(), candidates_.begin() + static_cast<std::ptrdiff_t>(k * plan));
  }
}

void CemSearch::Update(std::span<const float> costs) {
  const std::vector<int> order = StableArgsort(costs);
  best_costs_.push_back(costs[order[0]]);
  const size_t plan = mean_.size();
  const int k = options_.topk;
  for (size_t i = 0; i < plan; ++i) {
    double sum = 0;
    for (int e = 0; e < k; ++e) sum += candidates_[static_cast<size_t>(order[e]) * plan + i];
    const double m = sum / k;
    double sq = 0;
    for (int e = 0; e < k; ++e) {
      const double d = candidates_[static_cast<size_t>(order[e]) * plan + i] - m;
      sq += d * d;
    }
    mean_[i] = static_cast<float>(m);
    sigma_[i] = k > 1 ? static_cast<float>(std::sqrt(sq / (k - 1))) : 0.0f;
  }
  ++iteration_;
  if (!done()) Sample();
}

absl::StatusOr<CemResult> CemPlan(const WorldModel& model, const RolloutContext& context,
                                  const CemOptions& options, RolloutScratch& scratch, ComputePool& pool,
                                  std::span<const float> init_mean, std::span<const float> pinned) {
  if (absl::Status st = ValidateCemOptions(options); !st.ok()) return st;
  const int step_dim = model.step_action_dim();
  if (!init_mean.empty() && init_mean.size() != static_cast<size_t>(options.horizon) * step_dim) {
    return absl::InvalidArgumentError(
        absl::StrCat("init_mean: ", init_mean.size(), " values, expected ", options.horizon * step_dim));
  }
  if (pinned.size() > static_cast<size_t>(options.horizon) * step_dim) {
    return absl::InvalidArgumentError(
        absl::StrCat("pinned: ", pinned.size(), " values, the plan has ", options.horizon * step_dim));
  }
  CemSearch search(options, step_dim, model.normalized_action_low(), model.normalized_action_high(),
                   init_mean, pinned);
  CemResult result;
  std::vector<float> costs(options.samples);
  while (!search.done()) {
    RolloutProblem problem{context,      options.samples, options.horizon, search.candidates().data(),
                           costs.data(), nullptr};
    if (search.iteration() == 0) {
      if (absl::Status st = ValidateRolloutProblem(model, problem); !st.ok()) return st;
    }
    RunRollouts(model, std::span<const RolloutProblem>(&problem, 1), scratch, pool, &result.stats);
    result.iteration_costs.push_back(costs);
    search.Update(costs);
  }
  result.mean = search.mean();
  result.sigma = search.sigma();
  result.best_costs = search.best_costs();
  return result;
}

}  // namespace sparseplan
