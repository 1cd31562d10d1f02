// CostModel: predicts the engine time of a rollout batch from its shape, for SLO-aware sparsity.
//
// time(s) = c0 + c_rows * predictor rows + c_pairs * attention query-key pairs, fitted at model load
// from timed calibration rollouts at several drop ratios, then corrected online by an exponential
// moving average of measured / predicted time. Chunks (slices of a split job, whose length bounds how
// long others wait) are sized by a high percentile of that ratio instead: a bound on the mean would be
// broken by every slower-than-average chunk.
#ifndef SPARSEPLAN_SERVER_COST_MODEL_H_
#define SPARSEPLAN_SERVER_COST_MODEL_H_

#include <array>
#include <cstdint>
#include <functional>

#include "absl/synchronization/mutex.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"

namespace sparseplan::server {

// The shape of a rollout job: K candidates, H steps, S kept tokens, F0 observed frames.
struct RolloutShape {
  int candidates = 1;
  int horizon = 1;
  int kept_tokens = 1;
  int history_frames = 1;
};

// Thread-safe.
class CostModel {
 public:
  // Times a few small rollouts on `model` (a fraction of a second at the small scale).
  static CostModel Calibrate(const WorldModel& model, ComputePool& pool);
  // Uncalibrated: a model that predicts from the FLOP count at a nominal speed.
  CostModel(int num_hist, double c0, double c_rows, double c_pairs)
      : num_hist_(num_hist), c0_(c0), c_rows_(c_rows), c_pairs_(c_pairs) {}
  CostModel(const CostModel& o)
      : num_hist_(o.num_hist_), c0_(o.c0_), c_rows_(o.c_rows_), c_pairs_(o.c_pairs_) {}

  // Predicted engine seconds for one rollout job, including the online correction.
  double PredictSeconds(const RolloutShape& shape) const;
  // Feeds a measurement of a job whose prediction (uncorrected) was `predicted`.
  void Observe(double predicted_uncorrected, double measured_seconds);
  double RawPredictSeconds(const RolloutShape& shape) const;
  double correction() const;

  // Feeds the measurement of an engine call that ran chunks of split jobs (as well as Observe).
  void ObserveChunk(double predicted_uncorrected, double measured_seconds);
  // The 99th percentile of measured / predicted over the last kChunkWindow chunk calls (over a full
  // window of 64: the slowest): raw predicted seconds times this is what a chunk takes in 99 of 100
  // calls. correction() until kMinChunkSamples calls are seen, and never below it.
  double chunk_correction() const;
  static constexpr int kChunkWindow = 64;
  static constexpr int kMinChunkSamples = 8;

 private:
  int num_hist_;
  double c0_, c_rows_, c_pairs_;
  mutable absl::Mutex mu_;
  double correction_ ABSL_GUARDED_BY(mu_) = 1.0;
  std::array<double, kChunkWindow> chunk_ratios_ ABSL_GUARDED_BY(mu_){};  // ring buffer
  int64_t chunk_count_ ABSL_GUARDED_BY(mu_) = 0;                          // observations so far
};

// What a request with a latency budget runs with: the drop ratio and, for CEM, the iterations.
struct BudgetChoice {
  float drop_ratio = 0.0f;
  int iterations = 1;  // CEM iterations (1 for a ranking pass)
};

// The work a budgeted request asks for: `jobs` engine jobs (CEM iterations, or 1 ranking pass) of
// `candidates` x `horizon` over `history_frames` observed frames, on T tokens per frame.
struct BudgetedWork {
  int candidates = 1;
  int horizon = 1;
  int jobs = 1;
  bool ranking = false;        // a ranking pass: only the drop ratio can give
  bool full_selector = false;  // every token asked for: only CEM iterations can give
  int tokens = 1;              // T
  int history_frames = 1;
};

// Latency budgets degrade imagination before work is rejected: the smallest drop ratio up to
// kBudgetMaxDropTenths / 10 whose predicted completion (queue ahead + the request's own jobs) fits the
// budget; when none does, fewer CEM iterations at that ratio (at least kBudgetMinIterations), then the
// sparsest ratio (0.9) with the iterations that fit there (at least 1). `completion(own_seconds)` is the
// predicted time until work of own_seconds completes, the queue ahead included
// (Batcher::PredictedCompletionSeconds).
inline constexpr int kBudgetMaxDropTenths = 7;
inline constexpr int kBudgetMinIterations = 3;
BudgetChoice FitLatencyBudget(const CostModel& cost, const std::function<double(double)>& completion,
                              double budget_seconds, const BudgetedWork& work);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_COST_MODEL_H_
