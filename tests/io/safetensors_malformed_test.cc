// Malformed, truncated and hostile safetensors files: each fails to open with an InvalidArgument naming the
// file (and the tensor, when one is at fault) and the problem, from a path or a buffer, without recursing
// over deeply nested headers.
#include <cstddef>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/io/safetensors.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/io/safetensors_testing.h"

namespace sparseplan::io {
namespace {

using ::testing::HasSubstr;

struct Malformed {
  std::string name;
  std::string bytes;
  std::string keyword;
};

std::string Entry(const std::string& dtype, const std::string& shape, const std::string& offsets) {
  return absl::StrCat(R"({"dtype":")", dtype, R"(","shape":)", shape, R"(,"data_offsets":)", offsets, "}");
}

std::vector<Malformed> MalformedCases() {
  const std::string ok_t = Entry("F32", "[2]", "[0,8]");
  return {
      {"EmptyFile", "", "empty"},
      {"TruncatedHeaderLength", std::string("\x10\x00\x00\x00\x00", 5), "truncated"},
      {"HeaderLengthBeyondFile", LengthPrefix(100) + "{}", "beyond"},
      {"HeaderTooBig", LengthPrefix(kMaxHeaderBytes + 1) + "{}", "too big"},
      {"HeaderLengthHuge", LengthPrefix(~0ull) + "{}", "too big"},
      {"NotJson", RawFile("{\"a\": ", 0), "not valid JSON"},
      {"NotJsonGarbage", RawFile(std::string("\xff\xfe\0garbage", 10), 0), "not valid JSON"},
      {"EmptyHeader", RawFile("", 0), "not valid JSON"},
      {"NotAnObject", RawFile("[1, 2, 3]", 0), "not a JSON object"},
      {"EntryNotAnObject", RawFile(R"({"t": 5})", 0), "not an object"},
      {"UnknownDtype", RawFile(absl::StrCat(R"({"t":)", Entry("F8", "[2]", "[0,2]"), "}"), 2),
       "unknown dtype"},
      {"DtypeNotString", RawFile(R"({"t":{"dtype":1,"shape":[1],"data_offsets":[0,4]}})", 4), "dtype is not"},
      {"NegativeDim", RawFile(absl::StrCat(R"({"t":)", Entry("F32", "[-2]", "[0,8]"), "}"), 8), "negative"},
      {"FloatDim", RawFile(absl::StrCat(R"({"t":)", Entry("F32", "[2.0]", "[0,8]"), "}"), 8), "non-integer"},
      {"ShapeNotArray", RawFile(absl::StrCat(R"({"t":)", Entry("F32", "2", "[0,8]"), "}"), 8),
       "not an array"},
      {"ShapeOverflow",
       RawFile(absl::StrCat(R"({"t":)", Entry("F32", "[4294967296,4294967296]", "[0,8]"), "}"), 8),
       "overflows"},
      {"ShapeBytesMismatch", RawFile(absl::StrCat(R"({"t":)", Entry("F32", "[3]", "[0,8]"), "}"), 8),
       "needs 12"},
      {"ShapeBytesOverflow",
       RawFile(absl::StrCat(R"({"t":)", Entry("F64", "[2305843009213693952]", "[0,8]"), "}"), 8), "needs"},
      {"OffsetsOutOfRange", RawFile(absl::StrCat(R"({"t":)", Entry("F32", "[2]", "[4,12]"), "}"), 8),
       "out of range"},
      {"BeginAfterEnd", RawFile(absl::StrCat(R"({"t":)", Entry("F32", "[2]", "[8,0]"), "}"), 8),
       "begin > end"},
      {"NegativeOffset", RawFile(absl::StrCat(R"({"t":)", Entry("F32", "[2]", "[-8,0]"), "}"), 8),
       "data_offsets must be"},
      {"OffsetsWrongArity", RawFile(absl::StrCat(R"({"t":)", Entry("F32", "[2]", "[0,8,16]"), "}"), 16),
       "data_offsets must be"},
      {"OverlappingTensors",
       RawFile(absl::StrCat(R"({"a":)", ok_t, R"(,"b":)", Entry("F32", "[2]", "[4,12]"), "}"), 12),
       "overlap"},
      {"IdenticalRanges", RawFile(absl::StrCat(R"({"a":)", ok_t, R"(,"b":)", ok_t, "}"), 8), "overlap"},
      {"MetadataNotObject", RawFile(R"({"__metadata__": "pt"})", 0), "__metadata__ is not an object"},
      {"MetadataNotStringMap", RawFile(R"({"__metadata__": {"epochs": 3}})", 0), "not a string"},
      {"MissingDataOffsets", RawFile(R"({"t":{"dtype":"F32","shape":[2]}})", 8), "missing data_offsets"},
      {"MissingDtype", RawFile(R"({"t":{"shape":[2],"data_offsets":[0,8]}})", 8), "missing dtype"},
      {"MissingShape", RawFile(R"({"t":{"dtype":"F32","data_offsets":[0,8]}})", 8), "missing shape"},
      {"TruncatedDataSection", RawFile(absl::StrCat(R"({"t":)", ok_t, "}"), 5), "out of range"},
      {"UnknownKey", RawFile(R"({"t":{"dtype":"F32","shape":[2],"data_offsets":[0,8],"offsets":[0,8]}})", 8),
       "unknown key"},
  };
}

class MalformedTest : public testing::TestWithParam<Malformed> {};

TEST_P(MalformedTest, OpenFailsWithInvalidArgument) {
  const Malformed& c = GetParam();
  const std::string path = TempPath(c.name + ".safetensors");
  WriteBytes(path, c.bytes);
  auto file = SafetensorsFile::Open(path);
  ASSERT_FALSE(file.ok()) << c.name;
  EXPECT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument) << file.status();
  EXPECT_THAT(Message(file.status()), HasSubstr(c.keyword));
  EXPECT_THAT(Message(file.status()), HasSubstr(path));

  auto from_buffer = FromString(c.bytes, "buf.safetensors");
  ASSERT_FALSE(from_buffer.ok());
  EXPECT_EQ(from_buffer.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(from_buffer.status()), HasSubstr(c.keyword));
  EXPECT_THAT(Message(from_buffer.status()), testing::StartsWith("buf.safetensors: "));
}

INSTANTIATE_TEST_SUITE_P(Safetensors, MalformedTest, testing::ValuesIn(MalformedCases()),
                         [](const testing::TestParamInfo<Malformed>& info) { return info.param.name; });

TEST(SafetensorsTest, ErrorMessageNamesFileTensorAndProblem) {
  const std::string header = R"({"encoder.norm.weight":{"dtype":"F32","shape":[4],"data_offsets":[0,12]}})";
  auto file = FromString(RawFile(header, 16), "weights.safetensors");
  ASSERT_FALSE(file.ok());
  EXPECT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(
      Message(file.status()),
      "weights.safetensors: tensor 'encoder.norm.weight': data_offsets [0, 12] hold 12 bytes but shape [4] "
      "of F32 needs 16");
}

// Error paths must not recurse over the JSON tree: a header may nest arrays about as deep as it is long.
TEST(SafetensorsTest, DeeplyNestedHeaderFailsWithoutStackOverflow) {
  const size_t depth = 1 << 17;  // deep enough to overflow an 8 MiB stack if recursed
  const std::string nested = std::string(depth, '[') + std::string(depth, ']');
  for (const std::string& header :
       {nested, absl::StrCat(R"({"t":)", nested, "}"),
        absl::StrCat(R"({"t":)", Entry("F32", nested, "[0,0]"), "}"),
        absl::StrCat(R"({"t":)", Entry("F32", "[0]", nested), "}"),
        absl::StrCat(R"({"t":{"dtype":)", nested, R"(,"shape":[0],"data_offsets":[0,0]}})"),
        absl::StrCat(R"({"__metadata__":{"k":)", nested, "}}")}) {
    auto file = FromString(RawFile(header, 0));
    ASSERT_FALSE(file.ok());
    EXPECT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument);
  }
}

TEST(SafetensorsTest, TensorErrorsNameTheTensor) {
  auto file = FromString(RawFile(absl::StrCat(R"({"layer.0.bias":)", Entry("Q4", "[1]", "[0,1]"), "}"), 1));
  ASSERT_FALSE(file.ok());
  EXPECT_THAT(Message(file.status()), HasSubstr("tensor 'layer.0.bias'"));
  EXPECT_THAT(Message(file.status()), HasSubstr("'Q4'"));
}

TEST(SafetensorsTest, EveryTruncationOfAValidFileFailsCleanly) {
  const float x[4] = {1, 2, 3, 4};
  const std::string path = TempPath("truncate_src.safetensors");
  ASSERT_TRUE(WriteSafetensors(path, {{"x", DType::kF32, {4}, x}}, {{"k", "v"}}).ok());
  const std::string bytes = ReadBytes(path);
  for (size_t n = 0; n < bytes.size(); ++n) {
    auto file = FromString(bytes.substr(0, n));
    ASSERT_FALSE(file.ok()) << n;
    EXPECT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument) << n;
  }
  EXPECT_TRUE(FromString(bytes).ok());
}

}  // namespace
}  // namespace sparseplan::io
