// VitEncoder: the frozen ViT (DINO v1 / DINOv2 layout) that turns frames into patch tokens.
#ifndef SPARSEPLAN_CORE_MODEL_VIT_ENCODER_H_
#define SPARSEPLAN_CORE_MODEL_VIT_ENCODER_H_

#include <memory>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "core/io/model_bundle.h"
#include "core/model/preprocess.h"
#include "core/model/stage_times.h"
#include "core/ops/compute_pool.h"

namespace sparseplan {

// Encoder outputs for N frames.
struct EncoderOutput {
  int num_frames = 0;
  std::vector<float> patch_tokens;   // (N, P, E) after the final norm
  std::vector<float> cls;            // (N, E) after the final norm
  std::vector<float> cls_attention;  // (N, heads, P): last block's CLS-query softmax over the patch keys
};

// Immutable after Create; Encode may run concurrently from many threads (each with its own output).
class VitEncoder {
 public:
  // `weights` must outlive the encoder. Interpolates the stored positional embedding to the model's
  // grid when they differ (bicubic, DINO's offset convention).
  static absl::StatusOr<std::unique_ptr<VitEncoder>> Create(const io::EncoderConfig& config,
                                                            const io::EncoderWeights& weights);

  // Preprocesses and encodes `frames` (any size; resized to image_size). Errors name the frame index.
  absl::Status Encode(std::span<const ImageView> frames, ComputePool& pool, EncoderOutput* out,
                      StageTimes* times = nullptr) const;

  // Encodes already preprocessed images (N, 3, image_size, image_size).
  void EncodePreprocessed(const float* images, int n, ComputePool& pool, EncoderOutput* out) const;

  const io::EncoderConfig& config() const { return config_; }

 private:
  VitEncoder(const io::EncoderConfig& config, const io::EncoderWeights& weights)
      : config_(config), weights_(weights) {}

  io::EncoderConfig config_;
  const io::EncoderWeights& weights_;
  std::vector<float> pos_embed_;  // (1 + P, E) at the model's grid
};

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_MODEL_VIT_ENCODER_H_
