// The safetensors writer, checked through the reader: every dtype and the metadata round-trip; the data
// buffer is 8-byte aligned, no temporary is left behind, an overwrite leaves old mappings intact, and bad
// tensors are refused with errors naming the path and the tensor.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "core/io/safetensors.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/io/safetensors_testing.h"

namespace sparseplan::io {
namespace {

using ::testing::ElementsAre;
using ::testing::ElementsAreArray;
using ::testing::HasSubstr;

TEST(SafetensorsTest, RoundTripEveryDtype) {
  const std::vector<float> f32 = {0.0f, -1.5f, 3.25f, 1e-30f, -2e30f, 7.0f};
  const std::vector<double> f64 = {1.0, -0.125, 1e10};
  // Values not exactly representable in half/bf16, so the test also checks they are stored rounded.
  const std::vector<float> wide = {1.0f, -2.5f, 0.1f, 65504.0f, 1e-6f, 3.14159f};
  std::vector<uint16_t> f16, bf16;
  for (float v : wide) {
    f16.push_back(FloatToHalf(v));
    bf16.push_back(FloatToBFloat16(v));
  }
  const std::vector<uint8_t> u8 = {0, 1, 127, 128, 255};
  const std::vector<int8_t> i8 = {-128, -1, 0, 127};
  const std::vector<int32_t> i32 = {std::numeric_limits<int32_t>::min(), -1, 0, 42};
  const std::vector<int64_t> i64 = {std::numeric_limits<int64_t>::max(), -7};
  const float scalar = 42.0f;

  const std::string path = TempPath("all_dtypes.safetensors");
  ASSERT_TRUE(WriteSafetensors(path,
                               {
                                   {"f32", DType::kF32, {2, 3}, f32.data()},
                                   {"f16", DType::kF16, {6}, f16.data()},
                                   {"bf16", DType::kBF16, {3, 2}, bf16.data()},
                                   {"f64", DType::kF64, {3}, f64.data()},
                                   {"u8", DType::kU8, {5}, u8.data()},
                                   {"i8", DType::kI8, {2, 2}, i8.data()},
                                   {"i32", DType::kI32, {4}, i32.data()},
                                   {"i64", DType::kI64, {2, 1}, i64.data()},
                                   {"scalar", DType::kF32, {}, &scalar},
                                   {"empty", DType::kF32, {0, 5}, nullptr},
                               })
                  .ok());
  auto file = SafetensorsFile::Open(path);
  ASSERT_TRUE(file.ok()) << file.status();
  const SafetensorsFile& f = **file;
  EXPECT_EQ(f.path(), path);

  std::vector<std::string> names;
  for (const TensorView& t : f.tensors()) names.push_back(t.name);
  EXPECT_THAT(names, ElementsAre("bf16", "empty", "f16", "f32", "f64", "i32", "i64", "i8", "scalar", "u8"));

  EXPECT_THAT(*f.ReadFloat("f32"), ElementsAreArray(f32));
  EXPECT_THAT(f.Find("f32")->shape, ElementsAre(2, 3));
  EXPECT_EQ(f.Find("f32")->NumElements(), 6);

  auto half = f.ReadFloat("f16");
  ASSERT_TRUE(half.ok());
  auto bf = f.ReadFloat("bf16");
  ASSERT_TRUE(bf.ok());
  for (size_t i = 0; i < wide.size(); ++i) {
    EXPECT_EQ((*half)[i], HalfToFloat(f16[i]));
    EXPECT_NEAR((*half)[i], wide[i], std::abs(wide[i]) * 1e-3f + 1e-7f);
    EXPECT_EQ((*bf)[i], BFloat16ToFloat(bf16[i]));
    EXPECT_NEAR((*bf)[i], wide[i], std::abs(wide[i]) * 8e-3f);
  }
  EXPECT_EQ((*half)[3], 65504.0f);
  EXPECT_THAT(*f.ReadFloat("f64"), ElementsAre(1.0f, -0.125f, 1e10f));

  auto raw = [&](const std::string& name, const void* expect, size_t n) {
    const TensorView* t = f.Find(name);
    ASSERT_NE(t, nullptr) << name;
    ASSERT_EQ(t->bytes.size(), n) << name;
    EXPECT_EQ(std::memcmp(t->bytes.data(), expect, n), 0) << name;
  };
  raw("u8", u8.data(), u8.size());
  raw("i8", i8.data(), i8.size());
  raw("i32", i32.data(), i32.size() * 4);
  raw("i64", i64.data(), i64.size() * 8);
  EXPECT_EQ(f.Find("u8")->dtype, DType::kU8);
  EXPECT_EQ(f.Find("i64")->dtype, DType::kI64);

  const TensorView* s = f.Find("scalar");
  ASSERT_NE(s, nullptr);
  EXPECT_TRUE(s->shape.empty());
  EXPECT_EQ(s->NumElements(), 1);
  EXPECT_THAT(*f.ReadFloat("scalar"), ElementsAre(42.0f));

  const TensorView* e = f.Find("empty");
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(e->NumElements(), 0);
  EXPECT_TRUE(e->bytes.empty());
  EXPECT_TRUE(f.ReadFloat("empty")->empty());
  EXPECT_TRUE(f.metadata().empty());
}

TEST(SafetensorsTest, MetadataRoundTrip) {
  const std::map<std::string, std::string> meta = {{"format", "pt"},
                                                   {"config", R"({"dim": 384, "depth": 12})"},
                                                   {"empty", ""},
                                                   {"unicode", "\xc3\xa9t\xc3\xa9"}};
  const float x[2] = {1.0f, 2.0f};
  const std::string path = TempPath("meta.safetensors");
  ASSERT_TRUE(WriteSafetensors(path, {{"x", DType::kF32, {2}, x}}, meta).ok());
  auto file = SafetensorsFile::Open(path);
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_EQ((*file)->metadata(), meta);
  EXPECT_THAT(*(*file)->ReadFloat("x"), ElementsAre(1.0f, 2.0f));
}

TEST(SafetensorsTest, WriterAlignsDataAndLeavesNoTemporary) {
  const uint8_t b[3] = {1, 2, 3};
  const std::string path = TempPath("aligned.safetensors");
  for (const char* name : {"a", "ab", "abc", "abcd", "abcde", "abcdef", "abcdefg", "abcdefgh"}) {
    ASSERT_TRUE(WriteSafetensors(path, {{name, DType::kU8, {3}, b}}).ok());
    const std::string bytes = ReadBytes(path);
    ASSERT_GE(bytes.size(), 8u);
    uint64_t n = 0;
    for (int i = 7; i >= 0; --i) n = (n << 8) | static_cast<uint8_t>(bytes[i]);
    EXPECT_EQ((8 + n) % 8, 0u) << name;
    EXPECT_EQ(bytes.size(), 8 + n + 3);
    EXPECT_EQ(bytes.substr(8 + n), "\x01\x02\x03");
  }
  for (const auto& entry : std::filesystem::directory_iterator(std::filesystem::path(path).parent_path())) {
    EXPECT_EQ(entry.path().string().find(".tmp."), std::string::npos) << entry.path();
  }
}

TEST(SafetensorsTest, WriterOverwritesExistingFile) {
  const std::string path = TempPath("overwrite.safetensors");
  const float one = 1.0f, two = 2.0f;
  ASSERT_TRUE(WriteSafetensors(path, {{"v", DType::kF32, {}, &one}}).ok());
  auto first = SafetensorsFile::Open(path);
  ASSERT_TRUE(first.ok());
  ASSERT_TRUE(WriteSafetensors(path, {{"v", DType::kF32, {}, &two}}).ok());
  auto second = SafetensorsFile::Open(path);
  ASSERT_TRUE(second.ok());
  // The rename leaves the old mapping intact for a reader that still holds it.
  EXPECT_THAT(*(*first)->ReadFloat("v"), ElementsAre(1.0f));
  EXPECT_THAT(*(*second)->ReadFloat("v"), ElementsAre(2.0f));
}

TEST(SafetensorsTest, WriterErrors) {
  const float x = 0.0f;
  const std::string path = TempPath("writer_errors.safetensors");
  absl::Status s = WriteSafetensors(path, {{"a", DType::kF32, {}, &x}, {"a", DType::kF32, {}, &x}});
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(s), HasSubstr("duplicate"));
  EXPECT_THAT(Message(s), HasSubstr(path));

  s = WriteSafetensors(path, {{"neg", DType::kF32, {-1}, &x}});
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(s), HasSubstr("'neg'"));
  EXPECT_THAT(Message(s), HasSubstr("negative"));

  s = WriteSafetensors(path, {{"null", DType::kF32, {2}, nullptr}});
  EXPECT_THAT(Message(s), HasSubstr("null"));

  s = WriteSafetensors(path, {{"__metadata__", DType::kF32, {}, &x}});
  EXPECT_THAT(Message(s), HasSubstr("reserved"));

  const std::string missing_dir = TempPath("no/such/dir/x.safetensors");
  s = WriteSafetensors(missing_dir, {{"x", DType::kF32, {}, &x}});
  EXPECT_FALSE(s.ok());
  EXPECT_THAT(Message(s), HasSubstr(missing_dir));
}

}  // namespace
}  // namespace sparseplan::io
