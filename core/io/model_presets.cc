#include "core/io/model_presets.h"

#include "absl/strings/str_cat.h"

namespace sparseplan::io {
namespace {

void SetInputs(ModelConfig& c) {
  c.action.dim = 2;
  c.action.emb_dim = 10;
  c.action.mean = {0.0f, 0.0f};
  c.action.std = {1.0f, 1.0f};
  c.action.low = {-1.0f, -1.0f};
  c.action.high = {1.0f, 1.0f};
  c.frameskip = 5;
  c.proprio.dim = 4;
  c.proprio.emb_dim = 10;
  c.proprio.mean = {0.0f, 0.0f, 0.0f, 0.0f};
  c.proprio.std = {1.0f, 1.0f, 1.0f, 1.0f};
  c.alpha = 1.0f;
}

}  // namespace

ModelConfig DinoWmConfig(int encoder_depth) {
  ModelConfig c;
  c.name = "dinowm-scale";
  c.encoder = {
      EncoderVariant::kDinoV1, 224, 16, 384, encoder_depth, 6, 1536, 1e-6f, 14, 0.1f, {0.5f, 0.5f, 0.5f},
      {0.5f, 0.5f, 0.5f}};
  c.predictor = {6, 16, 64, 2048, 1e-5f, PosEmbedding::kSpatioTemporal, 3};
  SetInputs(c);
  return c;
}

ModelConfig SmallConfig() {
  ModelConfig c;
  c.name = "small";
  c.encoder = {EncoderVariant::kDinoV1, 64, 8, 64, 4, 4, 256, 1e-6f, 8, 0.1f, {0.5f, 0.5f, 0.5f},
               {0.5f, 0.5f, 0.5f}};
  c.predictor = {3, 4, 32, 256, 1e-5f, PosEmbedding::kSpatioTemporal, 3};
  SetInputs(c);
  return c;
}

absl::StatusOr<ModelConfig> PresetConfig(const std::string& name) {
  if (name == "dinowm") return DinoWmConfig();
  if (name == "small") return SmallConfig();
  return absl::InvalidArgumentError(absl::StrCat("preset: unknown '", name, "' (expected dinowm or small)"));
}

std::vector<std::string> PresetNames() { return {"dinowm", "small"}; }

}  // namespace sparseplan::io
