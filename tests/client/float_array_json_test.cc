// FloatArray from JSON (the CLI's candidates and executed actions) and image files.
#include "client/float_array_json.h"

#include <gtest/gtest.h>

#include <fstream>

#include "client/image_codec.h"

namespace sparseplan::client {
namespace {

TEST(FloatArrayJsonTest, NestedArraysGiveShapeAndValues) {
  auto a = ParseFloatArrayJson("[[[0.1, 0.2], [0.3, 0.4]], [[1, 2], [3, 4]]]", 3, "--candidates");
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(std::vector<int64_t>(a->shape().begin(), a->shape().end()), (std::vector<int64_t>{2, 2, 2}));
  EXPECT_FLOAT_EQ(a->values(1), 0.2f);
  EXPECT_FLOAT_EQ(a->values(7), 4.0f);
}

TEST(FloatArrayJsonTest, ProtobufJsonMappingAndWrapperKey) {
  auto a = ParseFloatArrayJson(R"({"candidates": {"shape": ["1", 2, "2"], "values": [1, 2, 3, 4]}})", 3,
                               "--candidates", "candidates");
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->shape(0), 1);
  EXPECT_EQ(a->values_size(), 4);
}

TEST(FloatArrayJsonTest, ErrorsNameTheFieldAndPosition) {
  auto ragged = ParseFloatArrayJson("[[[1, 2]], [[1, 2], [3, 4]]]", 3, "--candidates");
  ASSERT_FALSE(ragged.ok());
  EXPECT_NE(ragged.status().message().find("--candidates[1]"), std::string::npos);
  EXPECT_NE(ragged.status().message().find("ragged"), std::string::npos);
  auto rank = ParseFloatArrayJson("[[1, 2]]", 3, "--candidates");
  ASSERT_FALSE(rank.ok());
  EXPECT_NE(rank.status().message().find("--candidates[0][0]"), std::string::npos);
  auto text = ParseFloatArrayJson("[[[1, \"x\"]]]", 3, "--candidates");
  EXPECT_NE(text.status().message().find("--candidates[0][0][1]: expected a number"), std::string::npos);
  auto count = ParseFloatArrayJson(R"({"shape": [2, 2], "values": [1]})", 2, "f");
  EXPECT_NE(count.status().message().find("f.values"), std::string::npos);
  EXPECT_EQ(ParseFloatArrayJson("{", 3, "f").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReadFloatArrayJson("/nonexistent.json", 3, "--candidates").status().code(),
            absl::StatusCode::kNotFound);
}

TEST(ImageCodecTest, EncodesFramesAndReadsOnlyPngOrJpegFiles) {
  std::vector<uint8_t> rgb(8 * 8 * 3, 200);
  auto png = EncodeImage(rgb, 8, 8, ImageEncoding::kPng);
  ASSERT_TRUE(png.ok()) << png.status();
  EXPECT_EQ(png->encoded().substr(1, 3), "PNG");
  auto jpeg = EncodeImage(rgb, 8, 8, ImageEncoding::kJpeg);
  ASSERT_TRUE(jpeg.ok());
  EXPECT_EQ(static_cast<uint8_t>(jpeg->encoded()[0]), 0xFF);
  auto raw = EncodeImage(rgb, 8, 8, ImageEncoding::kRaw);
  ASSERT_TRUE(raw.ok());
  EXPECT_EQ(raw->raw().data().size(), rgb.size());
  EXPECT_EQ(EncodeImage(rgb, 9, 8, ImageEncoding::kPng).status().code(), absl::StatusCode::kInvalidArgument);

  const std::string dir = ::testing::TempDir();
  std::ofstream(dir + "/frame.png", std::ios::binary) << png->encoded();
  std::ofstream(dir + "/notes.txt") << "not an image";
  auto read = ReadImageFile(dir + "/frame.png", "--image");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->encoded(), png->encoded());
  auto bad = ReadImageFile(dir + "/notes.txt", "--image");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("--image"), std::string::npos);
  EXPECT_EQ(ReadImageFile(dir + "/missing.png", "--goal").status().code(), absl::StatusCode::kNotFound);
  EXPECT_FALSE(ParseImageEncoding("webp").ok());
}

}  // namespace
}  // namespace sparseplan::client
