// The safetensors reader on valid files: float reads (any alignment) and their errors, zero-size tensors,
// the empty header, open errors, and the dtype table.
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>

#include "core/io/safetensors.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/io/safetensors_testing.h"

namespace sparseplan::io {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

TEST(SafetensorsTest, ReadFloatErrors) {
  const uint8_t b[2] = {1, 2};
  const std::string path = TempPath("read_errors.safetensors");
  ASSERT_TRUE(WriteSafetensors(path, {{"bytes", DType::kU8, {2}, b}}).ok());
  auto file = SafetensorsFile::Open(path);
  ASSERT_TRUE(file.ok());
  EXPECT_EQ((*file)->ReadFloat("nope").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ((*file)->Find("nope"), nullptr);
  auto r = (*file)->ReadFloat("bytes");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(r.status()), HasSubstr("U8"));
}

// The data buffer begins at 8 + N; a foreign writer need not pad, so reads must cope with any alignment.
TEST(SafetensorsTest, ReadsUnalignedData) {
  std::string header = R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[1,9]},)"
                       R"("d":{"dtype":"F64","shape":[1],"data_offsets":[9,17]},)"
                       R"("h":{"dtype":"F16","shape":[1],"data_offsets":[17,19]}})";
  if ((8 + header.size()) % 2 == 0) header += ' ';  // odd start: misaligned for every multi-byte type
  std::string data(19, '\0');
  const float fa[2] = {1.25f, -8.0f};
  const double d = 0.5;
  const uint16_t h = FloatToHalf(3.0f);
  std::memcpy(&data[1], fa, 8);
  std::memcpy(&data[9], &d, 8);
  std::memcpy(&data[17], &h, 2);
  const std::string bytes = LengthPrefix(header.size()) + header + data;
  auto file = FromString(bytes);
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_THAT(*(*file)->ReadFloat("a"), ElementsAre(1.25f, -8.0f));
  EXPECT_THAT(*(*file)->ReadFloat("d"), ElementsAre(0.5f));
  EXPECT_THAT(*(*file)->ReadFloat("h"), ElementsAre(3.0f));
}

TEST(SafetensorsTest, ZeroSizeTensorsMayShareOffsets) {
  const std::string header = R"({"a":{"dtype":"F32","shape":[0],"data_offsets":[4,4]},)"
                             R"("b":{"dtype":"U8","shape":[4],"data_offsets":[0,4]},)"
                             R"("c":{"dtype":"I64","shape":[3,0],"data_offsets":[2,2]}})";
  auto file = FromString(RawFile(header, 4));
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_EQ((*file)->tensors().size(), 3u);
}

TEST(SafetensorsTest, EmptyHeaderObjectIsValid) {
  auto file = FromString(RawFile("{}", 0));
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_TRUE((*file)->tensors().empty());
}

TEST(SafetensorsTest, OpenMissingFile) {
  auto file = SafetensorsFile::Open(TempPath("does_not_exist.safetensors"));
  EXPECT_EQ(file.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(Message(file.status()), HasSubstr("does_not_exist.safetensors"));
}

TEST(SafetensorsTest, OpenDirectory) {
  const std::string dir = TempPath("a_directory");
  std::filesystem::create_directories(dir);
  auto file = SafetensorsFile::Open(dir);
  EXPECT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(file.status()), HasSubstr("regular file"));
}

TEST(SafetensorsTest, DTypeNames) {
  for (DType d : {DType::kF32, DType::kF16, DType::kBF16, DType::kU8, DType::kI8, DType::kI32, DType::kI64,
                  DType::kF64}) {
    auto parsed = ParseDType(DTypeName(d));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, d);
  }
  EXPECT_EQ(DTypeSize(DType::kBF16), 2u);
  EXPECT_EQ(DTypeSize(DType::kF64), 8u);
  auto bad = ParseDType("F8_E4M3");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(bad.status()), HasSubstr("F8_E4M3"));
}

}  // namespace
}  // namespace sparseplan::io
