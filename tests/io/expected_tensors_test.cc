// ExpectedTensors is the checkpoint contract of docs/BUNDLE.md: DINO-WM's tensor names and shapes, how the
// encoder variant, predictor pos embedding and visual tokens change them.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/io/model_bundle.h"
#include "core/io/model_config.h"
#include "core/io/model_presets.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sparseplan::io {
namespace {

using ::testing::ElementsAre;

std::map<std::string, std::vector<int64_t>> ExpectedMap(const ModelConfig& c) {
  std::map<std::string, std::vector<int64_t>> m;
  for (const ExpectedTensor& t : ExpectedTensors(c)) EXPECT_TRUE(m.emplace(t.name, t.shape).second) << t.name;
  return m;
}

TEST(ExpectedTensorsTest, DinoWmCheckpointContract) {
  const auto m = ExpectedMap(DinoWmConfig());
  // 6 encoder globals + 12 blocks x 12, 3 predictor globals + 6 layers x 11, 4 for the two embedders.
  EXPECT_EQ(m.size(), 6u + 12 * 12 + 3 + 6 * 11 + 4);
  EXPECT_THAT(m.at("predictor.transformer.layers.5.1.net.4.weight"), ElementsAre(404, 2048));
  EXPECT_THAT(m.at("predictor.pos_embedding"), ElementsAre(1, 588, 404));
  EXPECT_THAT(m.at("predictor.transformer.layers.0.0.to_qkv.weight"), ElementsAre(3072, 404));
  EXPECT_THAT(m.at("predictor.transformer.layers.0.0.to_out.0.weight"), ElementsAre(404, 1024));
  EXPECT_THAT(m.at("encoder.patch_embed.proj.weight"), ElementsAre(384, 3, 16, 16));
  EXPECT_THAT(m.at("encoder.pos_embed"), ElementsAre(1, 197, 384));
  EXPECT_THAT(m.at("encoder.cls_token"), ElementsAre(1, 1, 384));
  EXPECT_THAT(m.at("encoder.blocks.11.mlp.fc1.weight"), ElementsAre(1536, 384));
  EXPECT_THAT(m.at("action_encoder.patch_embed.weight"), ElementsAre(10, 10, 1));
  EXPECT_THAT(m.at("proprio_encoder.patch_embed.weight"), ElementsAre(10, 4, 1));
  EXPECT_EQ(m.count("predictor.transformer.layers.0.0.to_qkv.bias"), 0u);
  EXPECT_EQ(m.count("encoder.blocks.0.ls1.gamma"), 0u);
  EXPECT_EQ(m.count("encoder.mask_token"), 0u);
}

TEST(ExpectedTensorsTest, VariantsChangeTheContract) {
  ModelConfig c = DinoWmConfig(2);
  c.encoder.variant = EncoderVariant::kDinoV2;
  c.predictor.pos_embedding = PosEmbedding::kFrame;
  c.encoder.pos_embed_grid = 37;
  const auto m = ExpectedMap(c);
  EXPECT_THAT(m.at("encoder.blocks.1.ls1.gamma"), ElementsAre(384));
  EXPECT_THAT(m.at("encoder.blocks.1.ls2.gamma"), ElementsAre(384));
  EXPECT_THAT(m.at("predictor.pos_embedding"), ElementsAre(1, 3, 404));
  EXPECT_THAT(m.at("encoder.pos_embed"), ElementsAre(1, 1 + 37 * 37, 384));
  EXPECT_EQ(m.count("encoder.blocks.2.norm1.weight"), 0u);
}

TEST(ExpectedTensorsTest, ClsTokensShrinkOnlyThePredictorPosEmbedding) {
  ModelConfig patch = DinoWmConfig(2), cls = DinoWmConfig(2);
  cls.predictor.visual_tokens = VisualTokens::kCls;
  const auto mp = ExpectedMap(patch), mc = ExpectedMap(cls);
  // num_hist x 1 rows instead of num_hist x P; every other tensor (the encoder included) is unchanged.
  EXPECT_THAT(mc.at("predictor.pos_embedding"), ElementsAre(1, 3, 404));
  EXPECT_THAT(mp.at("predictor.pos_embedding"), ElementsAre(1, 588, 404));
  ASSERT_EQ(mc.size(), mp.size());
  for (const auto& [name, shape] : mp) {
    if (name != "predictor.pos_embedding") {
      EXPECT_EQ(mc.at(name), shape) << name;
    }
  }
  cls.predictor.pos_embedding = PosEmbedding::kFrame;
  EXPECT_THAT(ExpectedMap(cls).at("predictor.pos_embedding"), ElementsAre(1, 3, 404));
}

}  // namespace
}  // namespace sparseplan::io
