#include "tests/io/model_bundle_testing.h"

#include <unistd.h>

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/io/model_presets.h"

namespace sparseplan::io {
namespace {

namespace fs = std::filesystem;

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

}  // namespace

std::string Message(const absl::Status& s) { return std::string(s.message()); }

void ModelBundleTest::SetUp() {
  root_ = fs::path(testing::TempDir()) /
          absl::StrCat("model_bundle_test_", ::getpid(), "_",
                       testing::UnitTest::GetInstance()->current_test_info()->name());
  fs::remove_all(root_);
  dir_ = (root_ / "bundle").string();
  original_ = MakeRandomModelBundle(SmallConfig(), 5);
  ASSERT_TRUE(WriteModelBundle(*original_, dir_).ok());
}

void ModelBundleTest::TearDown() { fs::remove_all(root_); }

std::string ModelBundleTest::WeightsPath() const { return dir_ + "/weights.safetensors"; }

std::vector<Tensor> ModelBundleTest::ReadTensors() const {
  auto file = SafetensorsFile::Open(WeightsPath());
  EXPECT_TRUE(file.ok()) << file.status();
  std::vector<Tensor> out;
  for (const TensorView& v : (*file)->tensors())
    out.push_back({v.name, v.dtype, v.shape, std::vector<uint8_t>(v.bytes.begin(), v.bytes.end())});
  return out;
}

void ModelBundleTest::WriteTensors(const std::vector<Tensor>& tensors) const {
  std::vector<TensorToWrite> w;
  for (const Tensor& t : tensors) w.push_back({t.name, t.dtype, t.shape, t.bytes.data()});
  ASSERT_TRUE(WriteSafetensors(WeightsPath(), w).ok());
}

std::string ModelBundleTest::LoadErrorAfter(const std::function<void(std::vector<Tensor>&)>& edit) const {
  std::vector<Tensor> tensors = ReadTensors();
  edit(tensors);
  WriteTensors(tensors);
  auto b = LoadModelBundle(dir_);
  EXPECT_FALSE(b.ok());
  if (b.ok()) return "";
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument) << b.status();
  return Message(b.status());
}

Tensor& ModelBundleTest::Find(std::vector<Tensor>& tensors, const std::string& name) {
  auto it = std::find_if(tensors.begin(), tensors.end(), [&](const Tensor& t) { return t.name == name; });
  EXPECT_NE(it, tensors.end()) << name;
  return *it;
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

}  // namespace sparseplan::io
