// Model bundles that do not load: an invalid model.json names the field; every bad tensor (missing, wrong
// shape or dtype, NaN/Inf, unexpected, truncated file) is an InvalidArgument naming it, all problems in one
// message, long lists capped.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/io/model_bundle.h"
#include "core/io/safetensors.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/io/model_bundle_testing.h"

namespace sparseplan::io {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

namespace fs = std::filesystem;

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

}  // namespace
}  // namespace sparseplan::io
