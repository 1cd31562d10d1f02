// CLS-token bundles: they round-trip, and patch weights under a CLS config (or the reverse) are rejected with
// a hint at the other kind; an unknown predictor.visual_tokens in model.json names the field.
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/io/model_bundle.h"
#include "core/io/model_config.h"
#include "core/io/model_presets.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/io/model_bundle_testing.h"

namespace sparseplan::io {
namespace {

using ::testing::HasSubstr;

namespace fs = std::filesystem;

class ClsBundleTest : public testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::path(testing::TempDir()) /
            absl::StrCat("cls_bundle_test_", ::getpid(), "_",
                         testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  // Writes `weights_config`'s random weights with `json_config`'s model.json and returns the load status.
  absl::Status LoadMismatched(const ModelConfig& weights_config, const ModelConfig& json_config) {
    const std::string dir = (root_ / "b").string();
    EXPECT_TRUE(WriteModelBundle(*MakeRandomModelBundle(weights_config, 3), dir).ok());
    std::ofstream(dir + "/model.json") << ModelConfigToJson(json_config);
    return LoadModelBundle(dir).status();
  }

  fs::path root_;
};

TEST_F(ClsBundleTest, ClsBundleRoundTrips) {
  ModelConfig c = SmallConfig();
  c.predictor.visual_tokens = VisualTokens::kCls;
  auto original = MakeRandomModelBundle(c, 9);
  EXPECT_EQ(original->weights.predictor.pos_embedding.size(), 3u * 84);
  const std::string dir = (root_ / "cls").string();
  ASSERT_TRUE(WriteModelBundle(*original, dir).ok());
  auto loaded = LoadModelBundle(dir);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ((*loaded)->config.predictor.visual_tokens, VisualTokens::kCls);
  ExpectSameWeights((*loaded)->weights, original->weights);
}

TEST_F(ClsBundleTest, PatchWeightsUnderAClsConfigAreRejectedWithAHint) {
  ModelConfig cls = SmallConfig();
  cls.predictor.visual_tokens = VisualTokens::kCls;
  const absl::Status st = LoadMismatched(SmallConfig(), cls);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(st),
              HasSubstr("predictor.pos_embedding: shape [1, 192, 84] but the config needs [1, 3, 84]"));
  EXPECT_THAT(Message(st), HasSubstr("predictor.visual_tokens 'cls'"));
  EXPECT_THAT(Message(st), HasSubstr("num_hist 3 x 1 CLS token = 3 rows"));
  EXPECT_THAT(Message(st), HasSubstr("is this a patch-token model"));
  EXPECT_THAT(Message(st), HasSubstr("1 problem(s)"));
}

TEST_F(ClsBundleTest, ClsWeightsUnderAPatchConfigAreRejectedWithAHint) {
  ModelConfig cls = SmallConfig();
  cls.predictor.visual_tokens = VisualTokens::kCls;
  const absl::Status st = LoadMismatched(cls, SmallConfig());
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(st),
              HasSubstr("predictor.pos_embedding: shape [1, 3, 84] but the config needs [1, 192, 84]"));
  EXPECT_THAT(Message(st), HasSubstr("num_hist 3 x 64 patches = 192 rows"));
  EXPECT_THAT(Message(st), HasSubstr("is this a CLS-token model"));
}

TEST_F(ClsBundleTest, InvalidVisualTokensInModelJsonNamesTheField) {
  const std::string dir = (root_ / "bad").string();
  ASSERT_TRUE(WriteModelBundle(*MakeRandomModelBundle(SmallConfig(), 3), dir).ok());
  std::string text = ModelConfigToJson(SmallConfig());
  const std::string from = "\"visual_tokens\": \"patch\"";
  ASSERT_NE(text.find(from), std::string::npos) << text;
  text.replace(text.find(from), from.size(), "\"visual_tokens\": \"token\"");
  std::ofstream(dir + "/model.json") << text;
  const absl::Status st = LoadModelBundle(dir).status();
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(st), HasSubstr("predictor.visual_tokens: unknown 'token'"));
}

}  // namespace
}  // namespace sparseplan::io
