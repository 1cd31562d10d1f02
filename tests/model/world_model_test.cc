// WorldModel: creation from a bundle wires the parts up with the config's sizes, the normalized action bounds
// are (bound - mean) / std tiled over the frameskip, the embedders use the bundle's encoders, and bad bundles
// or folders are reported.
#include "core/model/world_model.h"

#include <unistd.h>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "core/model/embedders.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

using ::testing::HasSubstr;

std::string Message(const absl::Status& s) { return std::string(s.message()); }

io::ModelConfig ConfigWithStats() {
  io::ModelConfig c = io::SmallConfig();
  c.action.mean = {0.5f, -1.0f};
  c.action.std = {2.0f, 0.25f};
  c.action.low = {-3.0f, -2.0f};
  c.action.high = {1.0f, 0.0f};
  return c;
}

std::unique_ptr<WorldModel> MakeModel(const io::ModelConfig& c) {
  auto wm = WorldModel::Create(io::MakeRandomModelBundle(c, 31));
  EXPECT_TRUE(wm.ok()) << wm.status();
  return wm.ok() ? std::move(*wm) : nullptr;
}

TEST(WorldModelTest, SizesComeFromTheConfig) {
  auto wm = MakeModel(io::SmallConfig());
  ASSERT_NE(wm, nullptr);
  EXPECT_EQ(wm->num_patches(), 64);
  EXPECT_EQ(wm->visual_width(), 64);
  EXPECT_EQ(wm->token_width(), 84);
  EXPECT_EQ(wm->step_action_dim(), 10);
  EXPECT_EQ(wm->proprio_dim(), 4);
  EXPECT_EQ(wm->predictor().token_width(), 84);
  EXPECT_EQ(wm->encoder().config().image_size, 64);
}

TEST(WorldModelTest, NormalizedBoundsAreTiledOverTheFrameskip) {
  const io::ModelConfig c = ConfigWithStats();
  auto wm = MakeModel(c);
  ASSERT_NE(wm, nullptr);
  const std::vector<float>& low = wm->normalized_action_low();
  const std::vector<float>& high = wm->normalized_action_high();
  ASSERT_EQ(low.size(), 10u);
  ASSERT_EQ(high.size(), 10u);
  for (int d = 0; d < 10; ++d) {
    const int j = d % 2;
    EXPECT_FLOAT_EQ(low[d], (c.action.low[j] - c.action.mean[j]) / c.action.std[j]) << d;
    EXPECT_FLOAT_EQ(high[d], (c.action.high[j] - c.action.mean[j]) / c.action.std[j]) << d;
  }
  EXPECT_FLOAT_EQ(low[0], -1.75f);
  EXPECT_FLOAT_EQ(high[1], 4.0f);
}

TEST(WorldModelTest, EmbeddersUseTheBundlesEncoders) {
  auto wm = MakeModel(io::SmallConfig());
  ASSERT_NE(wm, nullptr);
  std::vector<float> actions(2 * 10), proprio(2 * 4);
  for (size_t i = 0; i < actions.size(); ++i) actions[i] = 0.1f * static_cast<float>(i) - 0.7f;
  for (size_t i = 0; i < proprio.size(); ++i) proprio[i] = 0.3f * static_cast<float>(i) - 1.0f;
  std::vector<float> a(2 * 12), a_ref(2 * 12), p(2 * 10), p_ref(2 * 10);
  wm->EmbedActions(actions.data(), 2, a.data(), 12);
  EmbedVectors(wm->bundle().weights.action_encoder, actions.data(), 2, a_ref.data(), 12);
  wm->EmbedProprio(proprio.data(), 2, p.data(), 10);
  EmbedVectors(wm->bundle().weights.proprio_encoder, proprio.data(), 2, p_ref.data(), 10);
  for (int r = 0; r < 2; ++r)
    for (int k = 0; k < 10; ++k) EXPECT_EQ(a[r * 12 + k], a_ref[r * 12 + k]);
  EXPECT_EQ(p, p_ref);
}

TEST(WorldModelTest, CreateRejectsInconsistentWeights) {
  auto bundle = io::MakeRandomModelBundle(io::SmallConfig(), 32);
  bundle->weights.encoder.pos_embed.resize(10);
  auto wm = WorldModel::Create(std::move(bundle));
  EXPECT_EQ(wm.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(wm.status()), HasSubstr("encoder.pos_embed"));
}

TEST(WorldModelTest, LoadReadsAWrittenBundleAndReportsMissingFolders) {
  const std::string dir =
      (std::filesystem::path(testing::TempDir()) / absl::StrCat("world_model_test_", ::getpid()) / "bundle")
          .string();
  const io::ModelConfig c = ConfigWithStats();
  ASSERT_TRUE(io::WriteModelBundle(*io::MakeRandomModelBundle(c, 33), dir).ok());
  auto wm = WorldModel::Load(dir);
  ASSERT_TRUE(wm.ok()) << wm.status();
  EXPECT_EQ((*wm)->bundle().path, dir);
  EXPECT_FLOAT_EQ((*wm)->normalized_action_low()[0], -1.75f);
  EXPECT_EQ(WorldModel::Load(dir + "-absent").status().code(), absl::StatusCode::kNotFound);
  std::filesystem::remove_all(std::filesystem::path(dir).parent_path());
}

}  // namespace
}  // namespace sparseplan
