// Model bundles that load: a written bundle loads back bit for bit (F32, and F16/BF16 converted), with the
// given config or a custom weights file name; missing folders and files are NotFound; ignorable tensors are
// ignored; the writer checks buffer sizes and random bundles are seeded.
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/io/model_bundle.h"
#include "core/io/model_config.h"
#include "core/io/model_presets.h"
#include "core/io/safetensors.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/io/model_bundle_testing.h"

namespace sparseplan::io {
namespace {

using ::testing::HasSubstr;

namespace fs = std::filesystem;

TEST_F(ModelBundleTest, WrittenBundleLoadsBackIdentically) {
  auto loaded = LoadModelBundle(dir_);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ((*loaded)->path, dir_);
  EXPECT_EQ(ModelConfigToJson((*loaded)->config), ModelConfigToJson(original_->config));
  ExpectSameWeights((*loaded)->weights, original_->weights);
  EXPECT_TRUE((*loaded)->weights.predictor.layers[0].to_qkv.b.empty());  // to_qkv has no bias
  // Sanity: the comparison sees real data (not two empty bundles).
  EXPECT_EQ((*loaded)->weights.encoder.blocks.size(), 4u);
  EXPECT_EQ((*loaded)->weights.predictor.layers[2].fc2.w.size(), 84u * 256u);
}

TEST_F(ModelBundleTest, LoadModelBundleFilesUsesTheGivenConfig) {
  auto loaded = LoadModelBundleFiles(original_->config, WeightsPath());
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  ExpectSameWeights((*loaded)->weights, original_->weights);
  // A config that disagrees with the file is reported tensor by tensor.
  ModelConfig deeper = original_->config;
  deeper.predictor.depth = 4;
  auto bad = LoadModelBundleFiles(deeper, WeightsPath());
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(bad.status()), HasSubstr("predictor.transformer.layers.3.0.norm.weight: missing"));
}

TEST_F(ModelBundleTest, CustomWeightsFileName) {
  ModelBundle b = *original_;
  b.config.weights_file = "other.safetensors";
  const std::string dir = (root_ / "custom").string();
  ASSERT_TRUE(WriteModelBundle(b, dir).ok());
  EXPECT_TRUE(fs::exists(dir + "/other.safetensors"));
  EXPECT_FALSE(fs::exists(dir + "/weights.safetensors"));
  auto loaded = LoadModelBundle(dir);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ((*loaded)->config.weights_file, "other.safetensors");
}

TEST_F(ModelBundleTest, MissingFilesAreNotFound) {
  EXPECT_EQ(LoadModelBundle((root_ / "absent").string()).status().code(), absl::StatusCode::kNotFound);
  const std::string empty = (root_ / "empty").string();
  fs::create_directories(empty);
  auto no_json = LoadModelBundle(empty);
  EXPECT_EQ(no_json.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(Message(no_json.status()), HasSubstr("model.json"));
  fs::remove(WeightsPath());
  auto no_weights = LoadModelBundle(dir_);
  EXPECT_EQ(no_weights.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(Message(no_weights.status()), HasSubstr("weights.safetensors"));
}

TEST_F(ModelBundleTest, IgnorableTensorsAreIgnored) {
  std::vector<Tensor> t = ReadTensors();
  t.push_back({"encoder.mask_token", DType::kF32, {1, 64}, std::vector<uint8_t>(64 * 4, 0)});
  t.push_back({"encoder.head.weight", DType::kF32, {3, 64}, std::vector<uint8_t>(3 * 64 * 4, 0)});
  WriteTensors(t);
  auto b = LoadModelBundle(dir_);
  ASSERT_TRUE(b.ok()) << b.status();
  ExpectSameWeights((*b)->weights, original_->weights);
}

TEST_F(ModelBundleTest, HalfPrecisionWeightsAreConvertedOnLoad) {
  for (DType dtype : {DType::kF16, DType::kBF16}) {
    ASSERT_TRUE(WriteModelBundle(*original_, dir_).ok());  // start from the F32 file each time
    std::vector<Tensor> tensors = ReadTensors();
    std::vector<float> rounded_patch_embed;
    for (Tensor& t : tensors) {
      const size_t n = t.bytes.size() / 4;
      std::vector<uint8_t> half(n * 2);
      for (size_t i = 0; i < n; ++i) {
        const float v = t.floats()[i];
        const uint16_t h = dtype == DType::kF16 ? FloatToHalf(v) : FloatToBFloat16(v);
        std::memcpy(half.data() + 2 * i, &h, 2);
        if (t.name == "encoder.patch_embed.proj.weight")
          rounded_patch_embed.push_back(dtype == DType::kF16 ? HalfToFloat(h) : BFloat16ToFloat(h));
      }
      t.bytes = std::move(half);
      t.dtype = dtype;
    }
    WriteTensors(tensors);
    auto b = LoadModelBundle(dir_);
    ASSERT_TRUE(b.ok()) << b.status();
    EXPECT_EQ((*b)->weights.encoder.patch_embed.w, rounded_patch_embed);
    EXPECT_NE((*b)->weights.encoder.patch_embed.w,
              original_->weights.encoder.patch_embed.w);  // really rounded
  }
}

TEST(WriteModelBundleTest, RejectsBuffersOfTheWrongSize) {
  auto b = MakeRandomModelBundle(SmallConfig(), 6);
  b->weights.predictor.layers[1].fc1.b.pop_back();
  const std::string dir =
      (fs::path(testing::TempDir()) / absl::StrCat("model_bundle_test_", ::getpid(), "_wrong_size")).string();
  const absl::Status st = WriteModelBundle(*b, dir);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(st), HasSubstr("predictor.transformer.layers.1.1.net.1.bias"));
  fs::remove_all(dir);
}

TEST(MakeRandomModelBundleTest, IsSeededAndShapedByTheConfig) {
  auto a = MakeRandomModelBundle(SmallConfig(), 1), b = MakeRandomModelBundle(SmallConfig(), 1),
       c = MakeRandomModelBundle(SmallConfig(), 2);
  EXPECT_EQ(a->weights.encoder.patch_embed.w, b->weights.encoder.patch_embed.w);
  EXPECT_NE(a->weights.encoder.patch_embed.w, c->weights.encoder.patch_embed.w);
  EXPECT_EQ(a->weights.encoder.patch_embed.w.size(), 64u * 3 * 8 * 8);
  EXPECT_EQ(a->weights.predictor.pos_embedding.size(), 3u * 64 * 84);
  // LayerNorm gammas start near 1, so random models stay well conditioned.
  double mean = 0;
  for (float g : a->weights.predictor.norm.gamma) mean += g;
  EXPECT_NEAR(mean / 84, 1.0, 0.1);
}

}  // namespace
}  // namespace sparseplan::io
