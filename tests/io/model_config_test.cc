// ParseModelConfig / ModelConfigToJson: docs/BUNDLE.md's example parses to the documented values, optional
// fields take their defaults, every invalid field is rejected with a message naming it (all problems in one
// error), and serialization round-trips every field.
#include "core/io/model_config.h"

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/io/model_presets.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace sparseplan::io {
namespace {

using nlohmann::json;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::Not;

std::string Message(const absl::Status& s) { return std::string(s.message()); }

// docs/BUNDLE.md's model.json example with its // comments removed.
constexpr char kExample[] = R"({
  "format": "sparseplan.bundle/1",
  "name": "pointmaze-small",
  "weights": "weights.safetensors",
  "encoder": {
    "variant": "dino_v1",
    "image_size": 64,
    "patch_size": 8,
    "width": 64,
    "depth": 2, "heads": 2, "mlp_width": 256,
    "layer_norm_eps": 1e-6,
    "pos_embed_grid": 8,
    "interpolate_offset": 0.1,
    "pixel_mean": [0.5, 0.5, 0.5], "pixel_std": [0.5, 0.5, 0.5]
  },
  "predictor": {
    "depth": 6, "heads": 16, "dim_head": 64, "mlp_width": 2048,
    "layer_norm_eps": 1e-5,
    "pos_embedding": "spatiotemporal",
    "num_hist": 3
  },
  "action":  {"dim": 2, "frameskip": 5, "emb_dim": 10,
              "mean": [0, 0], "std": [1, 1], "low": [-1, -1], "high": [1, 1]},
  "proprio": {"dim": 4, "emb_dim": 10, "mean": [0, 0, 0, 0], "std": [1, 1, 1, 1]},
  "objective": {"alpha": 1.0}
})";

json Example() { return json::parse(kExample); }

// The parse error message for a mutated example (empty when it parses).
std::string ErrorFor(const json& j) {
  auto c = ParseModelConfig(j.dump());
  if (c.ok()) return "";
  EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument);
  return Message(c.status());
}

TEST(ParseModelConfigTest, AcceptsTheDocumentedExample) {
  auto parsed = ParseModelConfig(kExample);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const ModelConfig& c = *parsed;
  EXPECT_EQ(c.name, "pointmaze-small");
  EXPECT_EQ(c.weights_file, "weights.safetensors");
  EXPECT_EQ(c.encoder.variant, EncoderVariant::kDinoV1);
  EXPECT_EQ(c.encoder.image_size, 64);
  EXPECT_EQ(c.encoder.patch_size, 8);
  EXPECT_EQ(c.encoder.width, 64);
  EXPECT_EQ(c.encoder.depth, 2);
  EXPECT_EQ(c.encoder.heads, 2);
  EXPECT_EQ(c.encoder.mlp_width, 256);
  EXPECT_FLOAT_EQ(c.encoder.layer_norm_eps, 1e-6f);
  EXPECT_EQ(c.encoder.pos_embed_grid, 8);
  EXPECT_FLOAT_EQ(c.encoder.interpolate_offset, 0.1f);
  EXPECT_FLOAT_EQ(c.encoder.pixel_mean[2], 0.5f);
  EXPECT_FLOAT_EQ(c.encoder.pixel_std[0], 0.5f);
  EXPECT_EQ(c.predictor.depth, 6);
  EXPECT_EQ(c.predictor.heads, 16);
  EXPECT_EQ(c.predictor.dim_head, 64);
  EXPECT_EQ(c.predictor.mlp_width, 2048);
  EXPECT_FLOAT_EQ(c.predictor.layer_norm_eps, 1e-5f);
  EXPECT_EQ(c.predictor.pos_embedding, PosEmbedding::kSpatioTemporal);
  EXPECT_EQ(c.predictor.num_hist, 3);
  EXPECT_EQ(c.action.dim, 2);
  EXPECT_EQ(c.frameskip, 5);
  EXPECT_EQ(c.action.emb_dim, 10);
  EXPECT_THAT(c.action.low, ElementsAre(-1.0f, -1.0f));
  EXPECT_THAT(c.action.high, ElementsAre(1.0f, 1.0f));
  EXPECT_EQ(c.proprio.dim, 4);
  EXPECT_THAT(c.proprio.std, ElementsAre(1.0f, 1.0f, 1.0f, 1.0f));
  EXPECT_TRUE(c.proprio.low.empty());
  EXPECT_FLOAT_EQ(c.alpha, 1.0f);
  // Derived sizes (docs/BUNDLE.md): P = (64 / 8)^2, D = E + 10 + 10, fs * A.
  EXPECT_EQ(c.num_patches(), 64);
  EXPECT_EQ(c.token_width(), 84);
  EXPECT_EQ(c.step_action_dim(), 10);
  EXPECT_EQ(c.predictor.inner(), 1024);
  EXPECT_EQ(c.encoder.head_dim(), 32);
}

TEST(ParseModelConfigTest, OptionalFieldsTakeTheirDefaults) {
  json j = Example();
  j.erase("name");
  j.erase("weights");
  j.erase("objective");
  for (const char* k :
       {"variant", "layer_norm_eps", "pos_embed_grid", "interpolate_offset", "pixel_mean", "pixel_std"})
    j["encoder"].erase(k);
  j["encoder"]["image_size"] = 96;  // G = 12
  j["predictor"].erase("pos_embedding");
  j["predictor"].erase("layer_norm_eps");
  for (const char* k : {"emb_dim", "mean", "std", "low", "high"}) j["action"].erase(k);
  j["proprio"].erase("mean");
  j["proprio"].erase("std");
  auto parsed = ParseModelConfig(j.dump());
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  const ModelConfig& c = *parsed;
  EXPECT_EQ(c.weights_file, "weights.safetensors");
  EXPECT_EQ(c.encoder.variant, EncoderVariant::kDinoV1);
  EXPECT_EQ(c.encoder.pos_embed_grid, 12);  // defaults to the model's grid
  EXPECT_FLOAT_EQ(c.encoder.interpolate_offset, 0.1f);
  EXPECT_EQ(c.predictor.pos_embedding, PosEmbedding::kSpatioTemporal);
  EXPECT_EQ(c.predictor.visual_tokens, VisualTokens::kPatch);  // absent: patch tokens
  EXPECT_FALSE(c.cls_tokens());
  EXPECT_EQ(c.predictor_tokens(), 144);
  EXPECT_EQ(c.action.emb_dim, 10);
  EXPECT_THAT(c.action.mean, ElementsAre(0.0f, 0.0f));
  EXPECT_THAT(c.action.std, ElementsAre(1.0f, 1.0f));
  EXPECT_THAT(c.action.low, ElementsAre(-1.0f, -1.0f));
  EXPECT_THAT(c.action.high, ElementsAre(1.0f, 1.0f));
  EXPECT_THAT(c.proprio.mean, ElementsAre(0.0f, 0.0f, 0.0f, 0.0f));
  EXPECT_FLOAT_EQ(c.alpha, 1.0f);
}

TEST(ParseModelConfigTest, ParsesTheAlternatives) {
  json j = Example();
  j["encoder"]["variant"] = "dinov2";
  j["predictor"]["pos_embedding"] = "frame";
  j["weights"] = "model.safetensors";
  j["objective"]["alpha"] = 0;
  auto c = ParseModelConfig(j.dump());
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->encoder.variant, EncoderVariant::kDinoV2);
  EXPECT_EQ(c->predictor.pos_embedding, PosEmbedding::kFrame);
  EXPECT_EQ(c->weights_file, "model.safetensors");
  EXPECT_EQ(c->alpha, 0.0f);
}

struct BadField {
  const char* name;
  void (*mutate)(json&);
  const char* message;
};

class ParseModelConfigErrorTest : public testing::TestWithParam<BadField> {};

TEST_P(ParseModelConfigErrorTest, NamesTheField) {
  json j = Example();
  GetParam().mutate(j);
  const std::string error = ErrorFor(j);
  EXPECT_THAT(error, HasSubstr(GetParam().message));
  EXPECT_THAT(error, HasSubstr("model.json: "));
}

INSTANTIATE_TEST_SUITE_P(
    Fields, ParseModelConfigErrorTest,
    testing::Values(
        BadField{"MissingEncoder", [](json& j) { j.erase("encoder"); }, "encoder: missing object"},
        BadField{"EncoderNotObject", [](json& j) { j["encoder"] = 3; }, "encoder: must be an object"},
        BadField{"MissingPredictor", [](json& j) { j.erase("predictor"); }, "predictor: missing object"},
        BadField{"HeadsZero", [](json& j) { j["encoder"]["heads"] = 0; },
                 "encoder.heads: must be in [1, 16777216], got 0"},
        BadField{"PredictorHeadsZero", [](json& j) { j["predictor"]["heads"] = 0; },
                 "predictor.heads: must be in"},
        BadField{"HeadsNotInteger", [](json& j) { j["encoder"]["heads"] = "2"; },
                 "encoder.heads: must be an integer"},
        BadField{"HeadsFraction", [](json& j) { j["encoder"]["heads"] = 2.5; },
                 "encoder.heads: must be an integer"},
        BadField{"MissingNumHist", [](json& j) { j["predictor"].erase("num_hist"); },
                 "predictor.num_hist: missing integer"},
        BadField{"ImageNotMultipleOfPatch", [](json& j) { j["encoder"]["image_size"] = 60; },
                 "encoder.image_size: must be a multiple of patch_size (8)"},
        BadField{"WidthNotMultipleOfHeads", [](json& j) { j["encoder"]["heads"] = 3; },
                 "encoder.width: must be a multiple of heads (3)"},
        BadField{"UnknownVariant", [](json& j) { j["encoder"]["variant"] = "dinov3"; },
                 "encoder.variant: unknown 'dinov3'"},
        BadField{"UnknownPosEmbedding", [](json& j) { j["predictor"]["pos_embedding"] = "learned"; },
                 "predictor.pos_embedding: unknown 'learned'"},
        BadField{"UnknownVisualTokens", [](json& j) { j["predictor"]["visual_tokens"] = "patches"; },
                 "predictor.visual_tokens: unknown 'patches' (expected patch or cls)"},
        BadField{"VisualTokensCaseSensitive", [](json& j) { j["predictor"]["visual_tokens"] = "CLS"; },
                 "predictor.visual_tokens: unknown 'CLS'"},
        BadField{"VisualTokensNotString", [](json& j) { j["predictor"]["visual_tokens"] = 1; },
                 "predictor.visual_tokens: must be a string"},
        BadField{"ActionStdZero",
                 [](json& j) {
                   j["action"]["std"] = {1, 0};
                 },
                 "action.std[1]: must be > 0"},
        BadField{"ProprioStdNegative",
                 [](json& j) {
                   j["proprio"]["std"] = {1, 1, -2, 1};
                 },
                 "proprio.std[2]: must be > 0"},
        BadField{"PixelStdZero",
                 [](json& j) {
                   j["encoder"]["pixel_std"] = {0.5, 0, 0.5};
                 },
                 "encoder.pixel_std[1]: must be > 0"},
        BadField{"LowNotBelowHigh",
                 [](json& j) {
                   j["action"]["low"] = {-1, 1};
                 },
                 "action.low[1]: must be < high"},
        BadField{"LowAboveHigh",
                 [](json& j) {
                   j["action"]["low"] = {2, -1};
                 },
                 "action.low[0]: must be < high"},
        BadField{"ActionMeanWrongLength",
                 [](json& j) {
                   j["action"]["mean"] = {0, 0, 0};
                 },
                 "action.mean: must be an array of 2 numbers"},
        BadField{"PixelMeanWrongLength",
                 [](json& j) {
                   j["encoder"]["pixel_mean"] = {0.5, 0.5};
                 },
                 "encoder.pixel_mean: must be an array of 3 numbers"},
        BadField{"ProprioStdNotArray", [](json& j) { j["proprio"]["std"] = 1; },
                 "proprio.std: must be an array of 4 numbers"},
        BadField{"ArrayWithString",
                 [](json& j) {
                   j["action"]["high"] = {1, "x"};
                 },
                 "action.high: elements must be finite numbers"},
        BadField{"BadFormat", [](json& j) { j["format"] = "sparseplan.bundle/2"; },
                 "format: unsupported 'sparseplan.bundle/2'"},
        BadField{"MissingFormat", [](json& j) { j.erase("format"); }, "format: missing string"},
        BadField{"WeightsOutsideFolder", [](json& j) { j["weights"] = "../w.safetensors"; },
                 "weights: must be a file name inside the bundle folder"},
        BadField{"NegativeAlpha", [](json& j) { j["objective"]["alpha"] = -1; },
                 "objective.alpha: must be >= 0"},
        BadField{"ZeroEps", [](json& j) { j["predictor"]["layer_norm_eps"] = 0; },
                 "predictor.layer_norm_eps: must be > 0"},
        BadField{"NegativeOffset", [](json& j) { j["encoder"]["interpolate_offset"] = -0.1; },
                 "encoder.interpolate_offset: must be >= 0"},
        BadField{"HugeEmbDim", [](json& j) { j["action"]["emb_dim"] = 65; }, "action.emb_dim: must be <= 64"},
        BadField{"MissingFrameskip", [](json& j) { j["action"].erase("frameskip"); },
                 "action.frameskip: missing integer"}),
    [](const testing::TestParamInfo<BadField>& info) { return std::string(info.param.name); });

TEST(ParseModelConfigTest, ParsesVisualTokens) {
  for (const auto& [name, kind] :
       {std::pair{"patch", VisualTokens::kPatch}, std::pair{"cls", VisualTokens::kCls}}) {
    json j = Example();
    j["predictor"]["visual_tokens"] = name;
    auto c = ParseModelConfig(j.dump());
    ASSERT_TRUE(c.ok()) << c.status();
    EXPECT_EQ(c->predictor.visual_tokens, kind) << name;
    EXPECT_STREQ(VisualTokensName(kind), name);
    EXPECT_EQ(json::parse(ModelConfigToJson(*c))["predictor"]["visual_tokens"], name);
    // Derived sizes: the encoder keeps its P patches; the predictor works on T tokens per frame.
    EXPECT_EQ(c->num_patches(), 64) << name;
    EXPECT_EQ(c->predictor_tokens(), kind == VisualTokens::kCls ? 1 : 64) << name;
    EXPECT_EQ(c->pos_embedding_rows(), kind == VisualTokens::kCls ? 3 : 192) << name;
    c->predictor.pos_embedding = PosEmbedding::kFrame;
    EXPECT_EQ(c->pos_embedding_rows(), 3) << name;
  }
  EXPECT_EQ(ParseVisualTokens("cls").value(), VisualTokens::kCls);
  const absl::Status bad = ParseVisualTokens("both").status();
  EXPECT_EQ(bad.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(bad), HasSubstr("predictor.visual_tokens: unknown 'both'"));
}

TEST(ParseModelConfigTest, RejectsTextThatIsNotAJsonObject) {
  for (const char* text : {"{not json", "", "{\"format\": }"}) {
    auto c = ParseModelConfig(text);
    EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument) << text;
    EXPECT_THAT(Message(c.status()), HasSubstr("not valid JSON")) << text;
  }
  EXPECT_THAT(Message(ParseModelConfig("[1, 2]").status()), HasSubstr("must be a JSON object"));
}

TEST(ParseModelConfigTest, ReportsSeveralProblemsInOneMessage) {
  json j = Example();
  j["encoder"]["heads"] = 0;
  j["predictor"]["pos_embedding"] = "learned";
  j["action"]["std"] = {0, 1};
  j["proprio"]["mean"] = {0};
  const std::string error = ErrorFor(j);
  EXPECT_THAT(error, HasSubstr("encoder.heads"));
  EXPECT_THAT(error, HasSubstr("predictor.pos_embedding"));
  EXPECT_THAT(error, HasSubstr("action.std[0]"));
  EXPECT_THAT(error, HasSubstr("proprio.mean"));
}

TEST(ParseModelConfigTest, ARejectedFieldCausesNoFollowOnProblems) {
  json j = Example();
  j["encoder"]["heads"] = 0;
  const std::string error = ErrorFor(j);
  EXPECT_THAT(error, HasSubstr("encoder.heads"));
  EXPECT_THAT(error, Not(HasSubstr("encoder.width")));
}

void ExpectSameConfig(const ModelConfig& a, const ModelConfig& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.weights_file, b.weights_file);
  EXPECT_EQ(a.encoder.variant, b.encoder.variant);
  EXPECT_EQ(a.encoder.image_size, b.encoder.image_size);
  EXPECT_EQ(a.encoder.patch_size, b.encoder.patch_size);
  EXPECT_EQ(a.encoder.width, b.encoder.width);
  EXPECT_EQ(a.encoder.depth, b.encoder.depth);
  EXPECT_EQ(a.encoder.heads, b.encoder.heads);
  EXPECT_EQ(a.encoder.mlp_width, b.encoder.mlp_width);
  EXPECT_EQ(a.encoder.layer_norm_eps, b.encoder.layer_norm_eps);
  EXPECT_EQ(a.encoder.pos_embed_grid, b.encoder.pos_embed_grid);
  EXPECT_EQ(a.encoder.interpolate_offset, b.encoder.interpolate_offset);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(a.encoder.pixel_mean[i], b.encoder.pixel_mean[i]);
    EXPECT_EQ(a.encoder.pixel_std[i], b.encoder.pixel_std[i]);
  }
  EXPECT_EQ(a.predictor.depth, b.predictor.depth);
  EXPECT_EQ(a.predictor.heads, b.predictor.heads);
  EXPECT_EQ(a.predictor.dim_head, b.predictor.dim_head);
  EXPECT_EQ(a.predictor.mlp_width, b.predictor.mlp_width);
  EXPECT_EQ(a.predictor.layer_norm_eps, b.predictor.layer_norm_eps);
  EXPECT_EQ(a.predictor.pos_embedding, b.predictor.pos_embedding);
  EXPECT_EQ(a.predictor.num_hist, b.predictor.num_hist);
  EXPECT_EQ(a.predictor.visual_tokens, b.predictor.visual_tokens);
  for (auto [x, y] : {std::pair{&a.action, &b.action}, std::pair{&a.proprio, &b.proprio}}) {
    EXPECT_EQ(x->dim, y->dim);
    EXPECT_EQ(x->emb_dim, y->emb_dim);
    EXPECT_EQ(x->mean, y->mean);
    EXPECT_EQ(x->std, y->std);
    EXPECT_EQ(x->low, y->low);
    EXPECT_EQ(x->high, y->high);
  }
  EXPECT_EQ(a.frameskip, b.frameskip);
  EXPECT_EQ(a.alpha, b.alpha);
}

TEST(ModelConfigToJsonTest, RoundTripsEveryField) {
  // Non-default values everywhere, with floats that are not short decimals, so lost fields show.
  ModelConfig c = SmallConfig();
  c.name = "round-trip";
  c.weights_file = "w.safetensors";
  c.encoder = {EncoderVariant::kDinoV2, 48, 6, 48, 3, 3, 96, 3.3e-7f, 5, 0.0f, {0.1f, 0.2f, 0.3f},
               {0.7f, 0.8f, 0.9f}};
  c.predictor = {2, 3, 7, 33, 2.5e-5f, PosEmbedding::kFrame, 2};
  c.action = {3, 6, {0.1f, -0.2f, 1.0f / 3.0f}, {2.0f, 0.5f, 0.3f}, {-3.0f, -1.0f, 0.0f}, {3.0f, 1.0f, 0.1f}};
  c.frameskip = 4;
  c.proprio = {2, 5, {0.25f, -7.5f}, {1.5f, 0.125f}, {}, {}};
  c.alpha = 0.3f;
  c.predictor.visual_tokens = VisualTokens::kCls;
  ModelConfig cls_spatial = SmallConfig();
  cls_spatial.predictor.visual_tokens = VisualTokens::kCls;
  for (const ModelConfig& config : {c, cls_spatial, SmallConfig(), DinoWmConfig()}) {
    const std::string text = ModelConfigToJson(config);
    auto parsed = ParseModelConfig(text);
    ASSERT_TRUE(parsed.ok()) << parsed.status() << "\n" << text;
    ExpectSameConfig(*parsed, config);
    EXPECT_EQ(ModelConfigToJson(*parsed), text);
  }
}

TEST(ModelPresetsTest, PresetsAreValidAndNamed) {
  for (const std::string& name : PresetNames()) {
    auto c = PresetConfig(name);
    ASSERT_TRUE(c.ok()) << name;
    EXPECT_TRUE(ParseModelConfig(ModelConfigToJson(*c)).ok()) << name;
  }
  EXPECT_EQ(DinoWmConfig().num_patches(), 196);
  EXPECT_EQ(DinoWmConfig().token_width(), 404);
  EXPECT_EQ(DinoWmConfig(2).encoder.depth, 2);
  EXPECT_EQ(SmallConfig().num_patches(), 64);
  EXPECT_THAT(Message(PresetConfig("huge").status()), HasSubstr("preset: unknown 'huge'"));
}

}  // namespace
}  // namespace sparseplan::io
