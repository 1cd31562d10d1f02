// ModelConfig: the architecture and statistics of a world model, as stored in a bundle's model.json.
// docs/BUNDLE.md is the schema; this file is its single parser.
#ifndef SPARSEPLAN_CORE_IO_MODEL_CONFIG_H_
#define SPARSEPLAN_CORE_IO_MODEL_CONFIG_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace sparseplan::io {

enum class EncoderVariant { kDinoV1, kDinoV2 };       // kDinoV2 adds LayerScale (ls1, ls2)
enum class PosEmbedding { kSpatioTemporal, kFrame };  // (num_hist*T, D) rows or (num_hist, D) rows
// Which encoder output the world model runs on (docs/BUNDLE.md, predictor.visual_tokens):
// kPatch: the P patch tokens of each frame (DINO-WM, Sparse Imagination); kCls: the single CLS token
// (the CLS-token baseline). T, the predictor's tokens per frame, is P or 1.
enum class VisualTokens { kPatch, kCls };

struct EncoderConfig {
  EncoderVariant variant = EncoderVariant::kDinoV1;
  int image_size = 224;  // square input side after preprocessing
  int patch_size = 16;
  int width = 384;  // E
  int depth = 12;
  int heads = 6;
  int mlp_width = 1536;
  float layer_norm_eps = 1e-6f;
  int pos_embed_grid = 14;  // side g of the stored pos_embed grid
  float interpolate_offset = 0.1f;
  float pixel_mean[3] = {0.5f, 0.5f, 0.5f};
  float pixel_std[3] = {0.5f, 0.5f, 0.5f};

  int grid() const { return image_size / patch_size; }  // G
  int num_patches() const { return grid() * grid(); }   // P
  int head_dim() const { return width / heads; }
};

struct PredictorConfig {
  int depth = 6;
  int heads = 16;
  int dim_head = 64;
  int mlp_width = 2048;
  float layer_norm_eps = 1e-5f;
  PosEmbedding pos_embedding = PosEmbedding::kSpatioTemporal;
  int num_hist = 3;
  VisualTokens visual_tokens = VisualTokens::kPatch;

  int inner() const { return heads * dim_head; }
};

// A raw vector input (action or proprio) with its normalization statistics.
struct VectorInputConfig {
  int dim = 2;              // raw dimensions
  int emb_dim = 10;         // embedding width in the token
  std::vector<float> mean;  // (dim) normalization: x' = (x - mean) / std
  std::vector<float> std;   // (dim), all > 0
  std::vector<float> low;   // (dim) raw bounds, actions only (empty for proprio)
  std::vector<float> high;  // (dim)
};

struct ModelConfig {
  std::string name;
  std::string weights_file = "weights.safetensors";
  EncoderConfig encoder;
  PredictorConfig predictor;
  VectorInputConfig action;
  int frameskip = 5;  // raw actions per predictor step
  VectorInputConfig proprio;
  float alpha = 1.0f;  // proprio weight in the objective

  // P: the encoder's patches per frame. Not the predictor's token count: see predictor_tokens().
  int num_patches() const { return encoder.num_patches(); }
  // T: tokens per frame the predictor, the goal and the cost work on (P patch tokens, or 1 CLS token).
  // Token subsets index [0, T); the spatio-temporal pos_embedding has num_hist * T rows.
  int predictor_tokens() const { return predictor.visual_tokens == VisualTokens::kCls ? 1 : num_patches(); }
  bool cls_tokens() const { return predictor.visual_tokens == VisualTokens::kCls; }
  // Rows of predictor.pos_embedding: num_hist * T (spatiotemporal) or num_hist (frame).
  int pos_embedding_rows() const {
    return predictor.pos_embedding == PosEmbedding::kSpatioTemporal ? predictor.num_hist * predictor_tokens()
                                                                    : predictor.num_hist;
  }
  int token_width() const { return encoder.width + proprio.emb_dim + action.emb_dim; }  // D
  int step_action_dim() const { return frameskip * action.dim; }                        // fs * A
};

// Parses and validates model.json text. Every problem names its field ("predictor.heads: must be > 0");
// all problems are reported in one InvalidArgument error.
absl::StatusOr<ModelConfig> ParseModelConfig(const std::string& json_text);

// "patch" / "cls" <-> VisualTokens. InvalidArgument names the field and the accepted values.
absl::StatusOr<VisualTokens> ParseVisualTokens(const std::string& name);
const char* VisualTokensName(VisualTokens v);

// Serializes a config to model.json text (the inverse of ParseModelConfig).
std::string ModelConfigToJson(const ModelConfig& config);

}  // namespace sparseplan::io

#endif  // SPARSEPLAN_CORE_IO_MODEL_CONFIG_H_
