#include "core/io/safetensors.h"

#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sparseplan::io {
namespace {

using ::testing::ElementsAre;
using ::testing::ElementsAreArray;
using ::testing::HasSubstr;

std::string TempPath(const std::string& name) {
  // Per-process directory so parallel ctest runs of this binary cannot collide.
  std::filesystem::path dir =
      std::filesystem::path(testing::TempDir()) / absl::StrCat("safetensors_test_", ::getpid());
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good()) << path;
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::string LengthPrefix(uint64_t n) {
  std::string s(8, '\0');
  for (int i = 0; i < 8; ++i) s[i] = static_cast<char>((n >> (8 * i)) & 0xff);
  return s;
}

// A raw file: length prefix, header text as given (no padding) and `data_bytes` bytes of data.
std::string RawFile(const std::string& header, size_t data_bytes) {
  std::string data(data_bytes, '\0');
  for (size_t i = 0; i < data_bytes; ++i) data[i] = static_cast<char>(i * 7 + 1);
  return LengthPrefix(header.size()) + header + data;
}

absl::StatusOr<std::unique_ptr<SafetensorsFile>> FromString(const std::string& bytes,
                                                            const std::string& name = "test.safetensors") {
  return SafetensorsFile::FromBuffer(
      std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()), name);
}

// Debian's abseil has its own string_view, which gmock's string matchers do not accept.
std::string Message(const absl::Status& s) { return std::string(s.message()); }

float Bits(uint32_t u) { return std::bit_cast<float>(u); }

// ---- round trips --------------------------------------------------------------------------------------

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

// ---- malformed files ------------------------------------------------------------------------------------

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

// ---- float conversions ---------------------------------------------------------------------------------

TEST(HalfTest, ExactCases) {
  EXPECT_EQ(FloatToHalf(0.0f), 0x0000);
  EXPECT_EQ(FloatToHalf(-0.0f), 0x8000);
  EXPECT_EQ(FloatToHalf(1.0f), 0x3c00);
  EXPECT_EQ(FloatToHalf(-2.0f), 0xc000);
  EXPECT_EQ(FloatToHalf(0.5f), 0x3800);
  EXPECT_EQ(FloatToHalf(65504.0f), 0x7bff);
  EXPECT_EQ(FloatToHalf(-65504.0f), 0xfbff);
  EXPECT_EQ(FloatToHalf(65519.0f), 0x7bff);  // below the midpoint to 65536
  EXPECT_EQ(FloatToHalf(65520.0f), 0x7c00);  // midpoint, ties to even (infinity)
  EXPECT_EQ(FloatToHalf(1e10f), 0x7c00);
  EXPECT_EQ(FloatToHalf(std::numeric_limits<float>::infinity()), 0x7c00);
  EXPECT_EQ(FloatToHalf(-std::numeric_limits<float>::infinity()), 0xfc00);
  const uint16_t nan = FloatToHalf(std::numeric_limits<float>::quiet_NaN());
  EXPECT_EQ(nan & 0x7c00, 0x7c00);
  EXPECT_NE(nan & 0x03ff, 0);
  // A NaN whose payload lives only in the low bits must not become infinity.
  const uint16_t low_nan = FloatToHalf(Bits(0x7f800001));
  EXPECT_TRUE(std::isnan(HalfToFloat(low_nan)));
  EXPECT_TRUE(std::isnan(HalfToFloat(FloatToHalf(Bits(0xffc00000)))));

  // Subnormals.
  EXPECT_EQ(FloatToHalf(std::ldexp(1.0f, -14)), 0x0400);     // smallest normal
  EXPECT_EQ(FloatToHalf(std::ldexp(1023.0f, -24)), 0x03ff);  // largest subnormal
  EXPECT_EQ(FloatToHalf(std::ldexp(1.0f, -24)), 0x0001);     // smallest subnormal
  EXPECT_EQ(FloatToHalf(-std::ldexp(1.0f, -24)), 0x8001);
  EXPECT_EQ(FloatToHalf(std::ldexp(1.0f, -25)), 0x0000);  // tie between 0 and 2^-24 -> even (0)
  EXPECT_EQ(FloatToHalf(std::ldexp(1.0f, -25) * 1.0001f), 0x0001);
  EXPECT_EQ(FloatToHalf(std::ldexp(3.0f, -25)), 0x0002);     // tie between 1 and 2 ulps -> even (2)
  EXPECT_EQ(FloatToHalf(std::ldexp(5.0f, -25)), 0x0002);     // tie between 2 and 3 ulps -> even (2)
  EXPECT_EQ(FloatToHalf(std::ldexp(2047.0f, -25)), 0x0400);  // rounds up into the smallest normal
  EXPECT_EQ(FloatToHalf(std::ldexp(1.0f, -26)), 0x0000);
  EXPECT_EQ(FloatToHalf(std::numeric_limits<float>::denorm_min()), 0x0000);
  EXPECT_EQ(FloatToHalf(-std::numeric_limits<float>::denorm_min()), 0x8000);

  // Normal rounding ties: 1 + 2^-11 is halfway between 1 and 1 + 2^-10.
  EXPECT_EQ(FloatToHalf(1.0f + std::ldexp(1.0f, -11)), 0x3c00);
  EXPECT_EQ(FloatToHalf(1.0f + std::ldexp(3.0f, -11)), 0x3c02);
  EXPECT_EQ(FloatToHalf(1.0f + std::ldexp(1.0f, -11) + std::ldexp(1.0f, -20)), 0x3c01);
  EXPECT_EQ(FloatToHalf(2.0f - std::ldexp(1.0f, -12)), 0x4000);  // mantissa carry into the exponent
}

TEST(HalfTest, ToFloat) {
  EXPECT_EQ(HalfToFloat(0x0000), 0.0f);
  EXPECT_TRUE(std::signbit(HalfToFloat(0x8000)));
  EXPECT_EQ(HalfToFloat(0x8000), 0.0f);
  EXPECT_EQ(HalfToFloat(0x3c00), 1.0f);
  EXPECT_EQ(HalfToFloat(0x7bff), 65504.0f);
  EXPECT_EQ(HalfToFloat(0x0001), std::ldexp(1.0f, -24));
  EXPECT_EQ(HalfToFloat(0x83ff), -std::ldexp(1023.0f, -24));
  EXPECT_EQ(HalfToFloat(0x0400), std::ldexp(1.0f, -14));
  EXPECT_EQ(HalfToFloat(0x7c00), std::numeric_limits<float>::infinity());
  EXPECT_EQ(HalfToFloat(0xfc00), -std::numeric_limits<float>::infinity());
  EXPECT_TRUE(std::isnan(HalfToFloat(0x7e00)));
  EXPECT_TRUE(std::isnan(HalfToFloat(0x7c01)));
}

TEST(HalfTest, EveryHalfRoundTrips) {
  for (uint32_t h = 0; h <= 0xffff; ++h) {
    const float f = HalfToFloat(static_cast<uint16_t>(h));
    if (std::isnan(f)) {
      EXPECT_TRUE(std::isnan(HalfToFloat(FloatToHalf(f)))) << h;
    } else {
      ASSERT_EQ(FloatToHalf(f), h) << h;
    }
  }
}

TEST(HalfTest, MidpointsRoundToEven) {
  // For every adjacent pair of finite positive halves, the float midpoint must round to the even one.
  for (uint32_t h = 0; h < 0x7bff; ++h) {
    const double lo = HalfToFloat(static_cast<uint16_t>(h));
    const double hi = HalfToFloat(static_cast<uint16_t>(h + 1));
    const float mid = static_cast<float>((lo + hi) / 2);  // exact: halves have 11 significant bits
    ASSERT_EQ(FloatToHalf(mid), (h & 1) ? h + 1 : h) << h;
    ASSERT_EQ(FloatToHalf(std::nextafter(mid, 0.0f)), h) << h;
    ASSERT_EQ(FloatToHalf(std::nextafter(mid, 1e9f)), h + 1) << h;
  }
}

TEST(BFloat16Test, ExactCases) {
  EXPECT_EQ(FloatToBFloat16(0.0f), 0x0000);
  EXPECT_EQ(FloatToBFloat16(-0.0f), 0x8000);
  EXPECT_EQ(FloatToBFloat16(1.0f), 0x3f80);
  EXPECT_EQ(FloatToBFloat16(-2.0f), 0xc000);
  EXPECT_EQ(FloatToBFloat16(Bits(0x3f808000)), 0x3f80);  // tie -> even
  EXPECT_EQ(FloatToBFloat16(Bits(0x3f818000)), 0x3f82);  // tie -> even (up)
  EXPECT_EQ(FloatToBFloat16(Bits(0x3f808001)), 0x3f81);
  EXPECT_EQ(FloatToBFloat16(Bits(0x3f807fff)), 0x3f80);
  EXPECT_EQ(FloatToBFloat16(Bits(0x3fffffff)), 0x4000);                   // carry into the exponent
  EXPECT_EQ(FloatToBFloat16(std::numeric_limits<float>::max()), 0x7f80);  // rounds to infinity
  EXPECT_EQ(FloatToBFloat16(std::numeric_limits<float>::infinity()), 0x7f80);
  EXPECT_EQ(FloatToBFloat16(-std::numeric_limits<float>::infinity()), 0xff80);
  EXPECT_EQ(FloatToBFloat16(Bits(0x00010000)), 0x0001);  // subnormal passes through
  EXPECT_EQ(FloatToBFloat16(std::numeric_limits<float>::denorm_min()), 0x0000);
  for (uint32_t nan_bits : {0x7fc00000u, 0x7f800001u, 0xff800001u, 0x7fffffffu, 0xffffffffu}) {
    EXPECT_TRUE(std::isnan(BFloat16ToFloat(FloatToBFloat16(Bits(nan_bits))))) << std::hex << nan_bits;
    EXPECT_EQ(FloatToBFloat16(Bits(nan_bits)) & 0x8000, (nan_bits >> 16) & 0x8000);
  }
  EXPECT_EQ(BFloat16ToFloat(0x3f80), 1.0f);
  EXPECT_EQ(BFloat16ToFloat(0x7f80), std::numeric_limits<float>::infinity());
  EXPECT_TRUE(std::signbit(BFloat16ToFloat(0x8000)));
}

TEST(BFloat16Test, EveryBFloat16RoundTrips) {
  for (uint32_t b = 0; b <= 0xffff; ++b) {
    const float f = BFloat16ToFloat(static_cast<uint16_t>(b));
    if (std::isnan(f)) {
      EXPECT_TRUE(std::isnan(BFloat16ToFloat(FloatToBFloat16(f)))) << b;
    } else {
      ASSERT_EQ(FloatToBFloat16(f), b) << b;
    }
  }
}

}  // namespace
}  // namespace sparseplan::io
