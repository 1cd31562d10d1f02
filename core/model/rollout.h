// Rollouts: imagine K candidate action chunks of H steps from an observed history, on a token subset,
// and score each against the goal. The hot path of planning.
#ifndef SPARSEPLAN_CORE_MODEL_ROLLOUT_H_
#define SPARSEPLAN_CORE_MODEL_ROLLOUT_H_

#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/status.h"
#include "core/model/predictor.h"
#include "core/model/stage_times.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"

namespace sparseplan {

// What one planning problem knows: the observed history and the goal (all borrowed, not owned).
// T = model.predictor_tokens() visual tokens per frame: the encoder's P patch tokens, or for a
// CLS-token model (predictor.visual_tokens "cls") its one CLS token (WorldModel::PredictorVisual).
struct RolloutContext {
  int history_frames = 1;                  // F0 in [1, num_hist]
  const float* history_visual = nullptr;   // (F0, T, E) encoder tokens
  const float* history_proprio = nullptr;  // (F0, Pd) normalized
  const float* history_actions = nullptr;  // (F0 - 1, fs*A) normalized actions executed between frames
  const float* goal_visual = nullptr;      // (T, E)
  const float* goal_proprio = nullptr;     // (Pd) normalized
  std::span<const int32_t> subset;  // (S) kept token indices in [0, T), strictly increasing ({0} for cls)
  float alpha = -1.0f;              // proprio weight; < 0 means the model's objective.alpha
};

// K candidates to imagine for one context. Outputs are written by RunRollouts.
struct RolloutProblem {
  RolloutContext context;
  int num_candidates = 0;             // K
  int horizon = 0;                    // H
  const float* candidates = nullptr;  // (K, H, fs*A) normalized
  float* costs = nullptr;             // (K) out
  float* final_tokens = nullptr;      // (K, S, D) out, the last predicted frame; optional
};

// Counters of one RunRollouts call.
struct RolloutStats {
  int64_t predictor_calls = 0;  // batched predictor invocations
  int64_t samples = 0;          // candidate windows processed
  int64_t tokens = 0;           // token rows processed by the predictor
  StageTimes times;
};

// Scratch owned by the caller and reused across calls; memory is bounded by the chunk size, not by
// K or H (no history replay, no growth across calls).
struct RolloutScratch {
  PredictorScratch predictor;
  std::vector<float> ring;   // (items, num_hist, S, D) the last num_hist frames of each candidate
  std::vector<float> input;  // (rows, D) the predictor batch
  std::vector<float> goal_proprio_emb;
  std::vector<PredictorSample> samples;
  // One per compute thread when chunks run side by side (see RunRollouts).
  std::vector<RolloutScratch> workers;
};

// Checks a problem against the model: shapes, history length, subset, finiteness of candidates.
// Errors name the field ("candidates[3][1][0]: not finite").
absl::Status ValidateRolloutProblem(const WorldModel& model, const RolloutProblem& problem);

// Runs every candidate of every problem. At each step t the candidates of all problems still active
// form one batched predictor call (split only to bound memory), so problems from many sessions share
// engine calls. With a pool of n > 1 threads, the candidates are split into min(n, candidates) (or a
// multiple of n) equal chunks that run side by side, each single-threaded, instead of splitting every
// operator across the pool: small operators cost less than their synchronization. Only fewer candidates
// than threads whose predictor calls are large (at least kSplitOperatorsMinFlops each) split every
// operator across the pool instead.
// Results are identical for any batching, chunking and thread count. Stage times in stats are summed over
// the threads that ran chunks side by side (thread-seconds, so they can exceed the wall time).
// REQUIRES: ValidateRolloutProblem(model, p).ok() for every p.
void RunRollouts(const WorldModel& model, std::span<const RolloutProblem> problems, RolloutScratch& scratch,
                 ComputePool& pool, RolloutStats* stats = nullptr);

// Rows of ring memory per candidate item; items are grouped so a group holds at most this many rows.
inline constexpr int64_t kRolloutChunkRows = 8192;

// Predictor FLOPs of one candidate's full-window call from which a lone candidate (fewer candidates than
// threads) splits its operators across the pool. Measured on 2 threads, one candidate at 50% drop: the
// pointmaze model (33 MFLOP per call at all tokens, H = 5) and the small preset (H = 2) ran about 40%
// slower split than on one thread; the DINO-WM-size predictor (11.6 GFLOP per call) 1.42x faster split.
inline constexpr double kSplitOperatorsMinFlops = 200e6;

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_MODEL_ROLLOUT_H_
