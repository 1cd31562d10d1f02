// CEM: the cross-entropy method over normalized action chunks (DINO-WM's planner, without its oracle:
// nothing here reads a success signal; it stops after a fixed number of iterations).
#ifndef SPARSEPLAN_CORE_PLAN_CEM_H_
#define SPARSEPLAN_CORE_PLAN_CEM_H_

#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "core/model/rollout.h"
#include "core/ops/rng.h"

namespace sparseplan {

// The longest plan a search or a candidate may have, in planned steps.
inline constexpr int kMaxHorizon = 64;

// The defaults are the paper's protocol (MPC-CEM, H 5, 100 samples, top 10, 10 iterations); requests that
// leave a setting unset get these (server/request_decoder.cc).
struct CemOptions {
  int horizon = 5;    // H planned steps (each fs raw actions)
  int samples = 100;  // N candidates per iteration, sample 0 is the current mean
  int topk = 10;      // elites kept per iteration
  int iterations = 10;
  float init_sigma = 1.0f;  // initial std in normalized action space
  uint64_t seed = 0;        // sampling seed: equal seeds give equal plans for any thread count
};

// InvalidArgument naming the field for out-of-range options (limits: H <= kMaxHorizon, N <= 4096, iters <=
// 100).
absl::Status ValidateCemOptions(const CemOptions& options);

// CEM as a state machine, so a batcher can interleave iterations of many sessions:
//   CemSearch s(...); while (!s.done()) { costs = imagine(s.candidates()); s.Update(costs); }
// Sampling per iteration: candidate 0 = clamp(mean); candidate k >= 1, step t, dim d (in that order):
// clamp(float(double(mean) + double(sigma) * rng.Normal())); elites: the topk lowest costs (stable);
// mean/sigma: their mean and unbiased std (0 when topk == 1), computed in double.
// Pinned prefix (real-time chunking): the first pinned.size() values of the flattened (H, step_dim) plan are
// held at `pinned` in every candidate and in the mean (sigma 0 there), unclamped: they are actions the robot
// executes anyway before a plan can reach it, so the search plans what follows them. The normals are drawn
// for every value as without pinning, so the free values' noise does not depend on the prefix length.
// Not thread-safe; one per planning request.
class CemSearch {
 public:
  // low/high: (step_dim) normalized bounds; init_mean: (H * step_dim) warm start or empty for zeros;
  // pinned: at most H * step_dim normalized values, or empty.
  // REQUIRES: ValidateCemOptions(options).ok(), pinned.size() <= H * step_dim.
  CemSearch(const CemOptions& options, int step_dim, std::span<const float> low, std::span<const float> high,
            std::span<const float> init_mean = {}, std::span<const float> pinned = {});

  bool done() const { return iteration_ >= options_.iterations; }
  int iteration() const { return iteration_; }
  // (N, H, step_dim) candidates of the current iteration.
  const std::vector<float>& candidates() const { return candidates_; }
  // Consumes the costs (N) of candidates(), updates mean/sigma and samples the next iteration.
  void Update(std::span<const float> costs);

  const std::vector<float>& mean() const { return mean_; }    // (H, step_dim): the plan
  const std::vector<float>& sigma() const { return sigma_; }  // (H, step_dim)
  // Lowest cost seen in each finished iteration.
  const std::vector<float>& best_costs() const { return best_costs_; }
  const CemOptions& options() const { return options_; }

 private:
  void Sample();

  CemOptions options_;
  int step_dim_;
  std::vector<float> low_, high_, pinned_;
  Rng rng_;
  int iteration_ = 0;
  std::vector<float> mean_, sigma_, candidates_, best_costs_;
};

struct CemResult {
  std::vector<float> mean;                          // (H, fs*A) normalized plan
  std::vector<float> sigma;                         // (H, fs*A)
  std::vector<float> best_costs;                    // (iterations)
  std::vector<std::vector<float>> iteration_costs;  // (iterations, N)
  RolloutStats stats;
};

// Runs a whole CEM search on one context (one rollout batch per iteration). pinned: a normalized prefix of
// the plan held fixed (CemSearch), at most H * step_dim values.
absl::StatusOr<CemResult> CemPlan(const WorldModel& model, const RolloutContext& context,
                                  const CemOptions& options, RolloutScratch& scratch, ComputePool& pool,
                                  std::span<const float> init_mean = {}, std::span<const float> pinned = {});

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_PLAN_CEM_H_
