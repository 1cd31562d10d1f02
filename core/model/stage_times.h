// StageTimes: where the engine's time goes, accumulated per call (the per-stage breakdown).
#ifndef SPARSEPLAN_CORE_MODEL_STAGE_TIMES_H_
#define SPARSEPLAN_CORE_MODEL_STAGE_TIMES_H_

#include <chrono>

namespace sparseplan {

// Seconds spent per stage; callers own one per request and pass it down (nullptr = not measured).
struct StageTimes {
  double encoder = 0;     // ViT encoder, all of it
  double qkv = 0;         // predictor QKV projections
  double attention = 0;   // predictor attention (scores, softmax, weighted sum)
  double out_proj = 0;    // predictor attention output projection
  double mlp = 0;         // predictor MLPs
  double norm_other = 0;  // LayerNorms, positional embeddings, token assembly, costs

  double predictor_total() const { return qkv + attention + out_proj + mlp + norm_other; }
  StageTimes& operator+=(const StageTimes& o) {
    encoder += o.encoder, qkv += o.qkv, attention += o.attention, out_proj += o.out_proj, mlp += o.mlp,
        norm_other += o.norm_other;
    return *this;
  }
};

// Adds the lifetime of the scope to *slot (no-op when slot is null).
class ScopedStageTimer {
 public:
  explicit ScopedStageTimer(double* slot) : slot_(slot) {
    if (slot_) start_ = std::chrono::steady_clock::now();
  }
  ~ScopedStageTimer() {
    if (slot_) slot_[0] += std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  ScopedStageTimer(const ScopedStageTimer&) = delete;
  ScopedStageTimer& operator=(const ScopedStageTimer&) = delete;

 private:
  double* slot_;
  std::chrono::steady_clock::time_point start_;
};

// Slot helper: &times->field, or nullptr when times is null.
#define SPARSEPLAN_STAGE(times, field) ((times) ? &(times)->field : nullptr)

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_MODEL_STAGE_TIMES_H_
