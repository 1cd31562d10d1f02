// Model bundles: a written bundle loads back bit for bit (F32, and F16/BF16 converted); missing folders and
// files are NotFound; every bad tensor (missing, wrong shape or dtype, NaN/Inf, unexpected, truncated file)
// is an InvalidArgument naming it, all problems in one message; ignorable tensors are ignored;
// ExpectedTensors is the checkpoint contract of docs/BUNDLE.md.
#include "core/io/model_bundle.h"

#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/io/model_config.h"
#include "core/io/model_presets.h"
#include "core/io/safetensors.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sparseplan::io {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::Not;

namespace fs = std::filesystem;

std::string Message(const absl::Status& s) { return std::string(s.message()); }

// A tensor read back from a file, to be modified and rewritten.
struct Tensor {
  std::string name;
  DType dtype = DType::kF32;
  std::vector<int64_t> shape;
  std::vector<uint8_t> bytes;

  float* floats() { return reinterpret_cast<float*>(bytes.data()); }
};

class ModelBundleTest : public testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::path(testing::TempDir()) /
            absl::StrCat("model_bundle_test_", ::getpid(), "_",
                         testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    dir_ = (root_ / "bundle").string();
    original_ = MakeRandomModelBundle(SmallConfig(), 5);
    ASSERT_TRUE(WriteModelBundle(*original_, dir_).ok());
  }
  void TearDown() override { fs::remove_all(root_); }

  std::string WeightsPath() const { return dir_ + "/weights.safetensors"; }

  std::vector<Tensor> ReadTensors() const {
    auto file = SafetensorsFile::Open(WeightsPath());
    EXPECT_TRUE(file.ok()) << file.status();
    std::vector<Tensor> out;
    for (const TensorView& v : (*file)->tensors())
      out.push_back({v.name, v.dtype, v.shape, std::vector<uint8_t>(v.bytes.begin(), v.bytes.end())});
    return out;
  }

  void WriteTensors(const std::vector<Tensor>& tensors) const {
    std::vector<TensorToWrite> w;
    for (const Tensor& t : tensors) w.push_back({t.name, t.dtype, t.shape, t.bytes.data()});
    ASSERT_TRUE(WriteSafetensors(WeightsPath(), w).ok());
  }

  // Rewrites the weights file after `edit` and returns the load error message (fails the test if it loads).
  std::string LoadErrorAfter(const std::function<void(std::vector<Tensor>&)>& edit) const {
    std::vector<Tensor> tensors = ReadTensors();
    edit(tensors);
    WriteTensors(tensors);
    auto b = LoadModelBundle(dir_);
    EXPECT_FALSE(b.ok());
    if (b.ok()) return "";
    EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument) << b.status();
    return Message(b.status());
  }

  static Tensor& Find(std::vector<Tensor>& tensors, const std::string& name) {
    auto it = std::find_if(tensors.begin(), tensors.end(), [&](const Tensor& t) { return t.name == name; });
    EXPECT_NE(it, tensors.end()) << name;
    return *it;
  }

  fs::path root_;
  std::string dir_;
  std::unique_ptr<ModelBundle> original_;
};

void ExpectSameLinear(const LinearWeights& a, const LinearWeights& b, const std::string& what) {
  EXPECT_EQ(a.out, b.out) << what;
  EXPECT_EQ(a.in, b.in) << what;
  EXPECT_EQ(a.w, b.w) << what;
  EXPECT_EQ(a.b, b.b) << what;
}

void ExpectSameNorm(const NormWeights& a, const NormWeights& b, const std::string& what) {
  EXPECT_EQ(a.gamma, b.gamma) << what;
  EXPECT_EQ(a.beta, b.beta) << what;
}

void ExpectSameWeights(const ModelWeights& a, const ModelWeights& b) {
  ExpectSameLinear(a.encoder.patch_embed, b.encoder.patch_embed, "patch_embed");
  EXPECT_EQ(a.encoder.cls_token, b.encoder.cls_token);
  EXPECT_EQ(a.encoder.pos_embed, b.encoder.pos_embed);
  ASSERT_EQ(a.encoder.blocks.size(), b.encoder.blocks.size());
  for (size_t i = 0; i < a.encoder.blocks.size(); ++i) {
    const EncoderBlockWeights &x = a.encoder.blocks[i], &y = b.encoder.blocks[i];
    const std::string w = absl::StrCat("encoder block ", i);
    ExpectSameNorm(x.norm1, y.norm1, w);
    ExpectSameNorm(x.norm2, y.norm2, w);
    ExpectSameLinear(x.qkv, y.qkv, w);
    ExpectSameLinear(x.proj, y.proj, w);
    ExpectSameLinear(x.fc1, y.fc1, w);
    ExpectSameLinear(x.fc2, y.fc2, w);
    EXPECT_EQ(x.ls1, y.ls1) << w;
    EXPECT_EQ(x.ls2, y.ls2) << w;
  }
  ExpectSameNorm(a.encoder.norm, b.encoder.norm, "encoder.norm");
  EXPECT_EQ(a.predictor.pos_embedding, b.predictor.pos_embedding);
  ASSERT_EQ(a.predictor.layers.size(), b.predictor.layers.size());
  for (size_t i = 0; i < a.predictor.layers.size(); ++i) {
    const PredictorLayerWeights &x = a.predictor.layers[i], &y = b.predictor.layers[i];
    const std::string w = absl::StrCat("predictor layer ", i);
    ExpectSameNorm(x.attn_norm, y.attn_norm, w);
    ExpectSameNorm(x.mlp_norm, y.mlp_norm, w);
    ExpectSameLinear(x.to_qkv, y.to_qkv, w);
    ExpectSameLinear(x.to_out, y.to_out, w);
    ExpectSameLinear(x.fc1, y.fc1, w);
    ExpectSameLinear(x.fc2, y.fc2, w);
  }
  ExpectSameNorm(a.predictor.norm, b.predictor.norm, "predictor.norm");
  ExpectSameLinear(a.action_encoder, b.action_encoder, "action_encoder");
  ExpectSameLinear(a.proprio_encoder, b.proprio_encoder, "proprio_encoder");
}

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

TEST_F(ModelBundleTest, InvalidModelJsonNamesTheField) {
  std::ofstream(dir_ + "/model.json") << "{\"format\": \"sparseplan.bundle/1\"}";
  auto b = LoadModelBundle(dir_);
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(b.status()), HasSubstr("model.json"));
  EXPECT_THAT(Message(b.status()), HasSubstr("encoder: missing object"));
}

TEST_F(ModelBundleTest, MissingTensorIsNamedWithItsShape) {
  const std::string error = LoadErrorAfter([](std::vector<Tensor>& t) {
    t.erase(std::find_if(t.begin(), t.end(), [](const Tensor& x) {
      return x.name == "predictor.transformer.layers.1.0.to_qkv.weight";
    }));
  });
  EXPECT_THAT(
      error, HasSubstr("predictor.transformer.layers.1.0.to_qkv.weight: missing (expected shape [384, 84])"));
  EXPECT_THAT(error, HasSubstr("1 problem(s)"));
}

TEST_F(ModelBundleTest, WrongShapeIsNamed) {
  const std::string error = LoadErrorAfter([](std::vector<Tensor>& t) {
    Find(t, "encoder.norm.weight").shape = {1, 64};
  });
  EXPECT_THAT(error, HasSubstr("encoder.norm.weight: shape [1, 64] but the config needs [64]"));
}

TEST_F(ModelBundleTest, NonFiniteValuesAreNamed) {
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    const std::string error = LoadErrorAfter(
        [&](std::vector<Tensor>& t) { Find(t, "action_encoder.patch_embed.weight").floats()[17] = bad; });
    EXPECT_THAT(error, HasSubstr("action_encoder.patch_embed.weight: contains NaN or Inf"));
    ASSERT_TRUE(WriteModelBundle(*original_, dir_).ok());  // restore for the next value
  }
}

TEST_F(ModelBundleTest, WrongDtypeIsNamed) {
  const std::string error =
      LoadErrorAfter([](std::vector<Tensor>& t) { Find(t, "encoder.norm.bias").dtype = DType::kI32; });
  EXPECT_THAT(error, HasSubstr("encoder.norm.bias: dtype I32"));
}

TEST_F(ModelBundleTest, UnexpectedTensorIsNamed) {
  const std::string error = LoadErrorAfter([](std::vector<Tensor>& t) {
    t.push_back({"predictor.extra.weight", DType::kF32, {2}, std::vector<uint8_t>(8, 0)});
  });
  EXPECT_THAT(error, HasSubstr("predictor.extra.weight: unexpected tensor"));
}

TEST_F(ModelBundleTest, TruncatedFileNamesTheTensorThatRunsPastTheEnd) {
  // The tensor whose data ends last is the one a truncation cuts.
  std::string last;
  {
    auto file = SafetensorsFile::Open(WeightsPath());
    ASSERT_TRUE(file.ok());
    const uint8_t* end = nullptr;
    for (const TensorView& v : (*file)->tensors()) {
      if (v.bytes.data() + v.bytes.size() > end) end = v.bytes.data() + v.bytes.size(), last = v.name;
    }
  }
  fs::resize_file(WeightsPath(), fs::file_size(WeightsPath()) - 4);
  auto b = LoadModelBundle(dir_);
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(b.status()), HasSubstr(last));
  EXPECT_THAT(Message(b.status()), HasSubstr("out of range"));
}

TEST_F(ModelBundleTest, SeveralProblemsAreReportedTogether) {
  const std::string error = LoadErrorAfter([](std::vector<Tensor>& t) {
    t.erase(std::find_if(t.begin(), t.end(), [](const Tensor& x) { return x.name == "encoder.cls_token"; }));
    Find(t, "predictor.pos_embedding").floats()[0] = std::numeric_limits<float>::quiet_NaN();
  });
  EXPECT_THAT(error, HasSubstr("2 problem(s)"));
  EXPECT_THAT(error, HasSubstr("encoder.cls_token: missing"));
  EXPECT_THAT(error, HasSubstr("predictor.pos_embedding: contains NaN or Inf"));
}

TEST_F(ModelBundleTest, LongProblemListsAreCapped) {
  // Dropping every encoder block tensor (4 blocks x 12) lists 20 problems and counts the rest.
  const std::string error = LoadErrorAfter([](std::vector<Tensor>& t) {
    t.erase(std::remove_if(t.begin(), t.end(),
                           [](const Tensor& x) { return x.name.rfind("encoder.blocks.", 0) == 0; }),
            t.end());
  });
  EXPECT_THAT(error, HasSubstr("and 28 more"));
  EXPECT_THAT(error, HasSubstr("encoder.blocks.0.norm1.weight: missing"));
  EXPECT_THAT(error, Not(HasSubstr("encoder.blocks.3.mlp.fc2.bias")));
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
  EXPECT_THAT(Message(st), HasSubstr("predictor.pos_embedding: shape [1, 192, 84] but the config needs [1, 3, 84]"));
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
  EXPECT_THAT(Message(st), HasSubstr("predictor.pos_embedding: shape [1, 3, 84] but the config needs [1, 192, 84]"));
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
