#include "core/model/world_model.h"

#include "core/model/embedders.h"

namespace sparseplan {

absl::StatusOr<std::unique_ptr<WorldModel>> WorldModel::Create(
    std::shared_ptr<const io::ModelBundle> bundle) {
  auto wm = std::unique_ptr<WorldModel>(new WorldModel());
  wm->bundle_ = std::move(bundle);
  const io::ModelConfig& c = wm->bundle_->config;
  auto encoder = VitEncoder::Create(c.encoder, wm->bundle_->weights.encoder);
  if (!encoder.ok()) return encoder.status();
  wm->encoder_ = std::move(*encoder);
  auto predictor = Predictor::Create(c, wm->bundle_->weights.predictor);
  if (!predictor.ok()) return predictor.status();
  wm->predictor_ = std::move(*predictor);
  const int fsA = c.step_action_dim();
  wm->action_low_.resize(fsA);
  wm->action_high_.resize(fsA);
  for (int d = 0; d < fsA; ++d) {
    const int j = d % c.action.dim;
    wm->action_low_[d] = (c.action.low[j] - c.action.mean[j]) / c.action.std[j];
    wm->action_high_[d] = (c.action.high[j] - c.action.mean[j]) / c.action.std[j];
  }
  return wm;
}

absl::StatusOr<std::unique_ptr<WorldModel>> WorldModel::Load(const std::string& dir) {
  auto bundle = io::LoadModelBundle(dir);
  if (!bundle.ok()) return bundle.status();
  return Create(std::shared_ptr<const io::ModelBundle>(std::move(*bundle)));
}

const float* WorldModel::PredictorVisual(const EncoderOutput& out, int frame) const {
  const int64_t E = visual_width();
  if (cls_tokens()) return out.cls.data() + frame * E;
  return out.patch_tokens.data() + frame * static_cast<int64_t>(num_patches()) * E;
}

void WorldModel::EmbedActions(const float* actions, int64_t count, float* out, int64_t ld_out) const {
  EmbedVectors(bundle_->weights.action_encoder, actions, count, out, ld_out);
}

void WorldModel::EmbedProprio(const float* proprio, int64_t count, float* out, int64_t ld_out) const {
  EmbedVectors(bundle_->weights.proprio_encoder, proprio, count, out, ld_out);
}

}  // namespace sparseplan
