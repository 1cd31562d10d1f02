// Predictor: the DINO-WM ViT predictor over F frames x S kept tokens (frame-major). A frame has
// T = ModelConfig::predictor_tokens() tokens: the P encoder patches, or the one CLS token of a
// CLS-token model; S <= T are kept.
#ifndef SPARSEPLAN_CORE_MODEL_PREDICTOR_H_
#define SPARSEPLAN_CORE_MODEL_PREDICTOR_H_

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "core/io/model_bundle.h"
#include "core/model/stage_times.h"
#include "core/ops/compute_pool.h"

namespace sparseplan {

// One sample of a packed predictor batch: frames x S rows starting at row_offset, holding the tokens
// patch_indices[0..S) (sorted, < T) of each frame.
struct PredictorSample {
  int64_t row_offset = 0;
  int frames = 1;                          // 1..num_hist
  int tokens_per_frame = 0;                // S
  const int32_t* patch_indices = nullptr;  // (S) token indices in [0, T) ({0} for a CLS-token model)
  const int32_t* groups = nullptr;         // (S) two-group attention mask ids, or nullptr
};

// Per-caller scratch, grown on demand and reused across calls (allocation once per batch size).
struct PredictorScratch {
  std::vector<float> h, qkv, attn, mlp;
};

class Predictor {
 public:
  // `weights` must outlive the predictor.
  static absl::StatusOr<std::unique_ptr<Predictor>> Create(const io::ModelConfig& config,
                                                           const io::PredictorWeights& weights);

  // Validates a sample list against `rows` and the model (frames, S, indices range and order).
  absl::Status Validate(std::span<const PredictorSample> samples, int64_t rows) const;

  // Runs the predictor in place: tokens (rows, D) in -> predicted tokens (rows, D) out; the output
  // of frame f predicts frame f + 1. Samples are processed in chunks of at most max_chunk_rows rows
  // (memory bound); results do not depend on chunking or thread count.
  // REQUIRES: Validate(samples, rows).ok(). Thread-safe for distinct tokens/scratch.
  void Forward(std::span<const PredictorSample> samples, float* tokens, int64_t rows,
               PredictorScratch& scratch, ComputePool& pool, StageTimes* times = nullptr) const;

  int token_width() const { return D_; }
  // T: tokens per frame (P for patch-token models, 1 for CLS-token models).
  int tokens_per_frame() const { return T_; }
  int num_hist() const { return config_.num_hist; }
  const io::PredictorConfig& config() const { return config_; }

  // Useful FLOPs of one sample's forward (linear layers + unmasked attention), for benchmarks.
  double SampleFlops(int frames, int tokens_per_frame) const;

  // Upper bound on rows per internal chunk (8192: ~70 MB of scratch at DINO-WM scale).
  static constexpr int64_t kMaxChunkRows = 8192;

 private:
  Predictor(const io::PredictorConfig& config, const io::PredictorWeights& weights, int D, int T)
      : config_(config), weights_(weights), D_(D), T_(T) {}
  void ForwardChunk(std::span<const PredictorSample> samples, float* tokens, int64_t rows,
                    PredictorScratch& scratch, ComputePool& pool, StageTimes* times) const;

  io::PredictorConfig config_;
  const io::PredictorWeights& weights_;
  int D_, T_;
};

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_MODEL_PREDICTOR_H_
