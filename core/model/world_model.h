// WorldModel: one loaded model (encoder, embedders, predictor) over an immutable bundle.
#ifndef SPARSEPLAN_CORE_MODEL_WORLD_MODEL_H_
#define SPARSEPLAN_CORE_MODEL_WORLD_MODEL_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/io/model_bundle.h"
#include "core/model/predictor.h"
#include "core/model/vit_encoder.h"

namespace sparseplan {

// Immutable after creation; every method is const and safe to call from many threads at once.
class WorldModel {
 public:
  // Takes shared ownership of the bundle's weights.
  static absl::StatusOr<std::unique_ptr<WorldModel>> Create(std::shared_ptr<const io::ModelBundle> bundle);
  // LoadModelBundle(dir) + Create.
  static absl::StatusOr<std::unique_ptr<WorldModel>> Load(const std::string& dir);

  const io::ModelConfig& config() const { return bundle_->config; }
  const io::ModelBundle& bundle() const { return *bundle_; }
  const VitEncoder& encoder() const { return *encoder_; }
  const Predictor& predictor() const { return *predictor_; }

  int num_patches() const { return config().num_patches(); }  // P, the encoder's patches
  // T: visual tokens per frame the predictor, goal and cost use (P, or 1 for a CLS-token model).
  int predictor_tokens() const { return config().predictor_tokens(); }
  bool cls_tokens() const { return config().cls_tokens(); }
  int visual_width() const { return config().encoder.width; }         // E
  int token_width() const { return config().token_width(); }          // D
  int step_action_dim() const { return config().step_action_dim(); }  // fs * A
  int proprio_dim() const { return config().proprio.dim; }

  // The visual tokens of encoded frame `frame` that the world model runs on: (T, E), i.e. the P patch
  // tokens, or the CLS token (after the final norm) of a CLS-token model. REQUIRES: frame < out.num_frames.
  const float* PredictorVisual(const EncoderOutput& out, int frame) const;

  // Embeds normalized step actions (count, fs*A) / proprio (count, Pd) into rows with stride ld_out.
  void EmbedActions(const float* actions, int64_t count, float* out, int64_t ld_out) const;
  void EmbedProprio(const float* proprio, int64_t count, float* out, int64_t ld_out) const;

  // Bounds of a normalized step action (fs*A), from the raw action bounds.
  const std::vector<float>& normalized_action_low() const { return action_low_; }
  const std::vector<float>& normalized_action_high() const { return action_high_; }

 private:
  WorldModel() = default;

  std::shared_ptr<const io::ModelBundle> bundle_;
  std::unique_ptr<VitEncoder> encoder_;
  std::unique_ptr<Predictor> predictor_;
  std::vector<float> action_low_, action_high_;
};

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_MODEL_WORLD_MODEL_H_
