// PreprocessFrame: rejects bad frames with messages naming the problem, normalizes each channel with the
// config's statistics into planar output, honours row_stride, and resizes other sizes bilinearly.
#include "core/model/preprocess.h"

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/io/model_config.h"
#include "core/io/model_presets.h"
#include "core/ops/rng.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

using ::testing::HasSubstr;

// Debian's abseil has its own string_view, which gmock's string matchers do not accept.
std::string Message(const absl::Status& s) { return std::string(s.message()); }

io::EncoderConfig Config() {
  io::EncoderConfig c = io::SmallConfig().encoder;  // image_size 64
  const float mean[3] = {0.485f, 0.456f, 0.406f}, stdv[3] = {0.229f, 0.224f, 0.225f};
  for (int i = 0; i < 3; ++i) c.pixel_mean[i] = mean[i], c.pixel_std[i] = stdv[i];
  return c;
}

std::vector<uint8_t> RandomPixels(int h, int w, uint64_t seed) {
  Rng rng(seed);
  std::vector<uint8_t> px(static_cast<size_t>(h) * w * 3);
  for (uint8_t& p : px) p = static_cast<uint8_t>(rng.UniformInt(256));
  return px;
}

float Normalized(const io::EncoderConfig& c, int channel, uint8_t v) {
  return (v / 255.0f - c.pixel_mean[channel]) / c.pixel_std[channel];
}

TEST(PreprocessFrameTest, RejectsBadFrames) {
  const io::EncoderConfig c = Config();
  std::vector<uint8_t> px = RandomPixels(64, 64, 1);
  std::vector<float> out(3 * 64 * 64);
  struct Case {
    ImageView frame;
    std::string message;
  } cases[] = {
      {{nullptr, 64, 64, 3, 0}, "no pixel data"},
      {{px.data(), 64, 48, 4, 0}, "channels must be 3"},
      {{px.data(), 0, 64, 3, 0}, "outside 1..8192"},
      {{px.data(), 64, 0, 3, 0}, "outside 1..8192"},
      {{px.data(), -3, 64, 3, 0}, "outside 1..8192"},
      {{px.data(), 1, 8193, 3, 0}, "8193x1 outside"},
      {{px.data(), 64, 64, 3, 64 * 3 - 1}, "row_stride smaller than width * 3"},
  };
  for (const Case& k : cases) {
    const absl::Status st = PreprocessFrame(c, k.frame, out.data());
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << k.message;
    EXPECT_THAT(Message(st), HasSubstr(k.message));
  }
}

TEST(PreprocessFrameTest, NormalizesEachChannelIntoPlanarLayout) {
  const io::EncoderConfig c = Config();
  const int S = c.image_size;
  std::vector<uint8_t> px = RandomPixels(S, S, 2);
  const int y = 3, x = 5;
  uint8_t* p = px.data() + (y * S + x) * 3;
  p[0] = 10, p[1] = 128, p[2] = 255;
  std::vector<float> out(3 * S * S);
  ASSERT_TRUE(PreprocessFrame(c, {px.data(), S, S, 3, 0}, out.data()).ok());
  EXPECT_NEAR(out[(0 * S + y) * S + x], (10 / 255.0 - 0.485) / 0.229, 1e-5);
  EXPECT_NEAR(out[(1 * S + y) * S + x], (128 / 255.0 - 0.456) / 0.224, 1e-5);
  EXPECT_NEAR(out[(2 * S + y) * S + x], (255 / 255.0 - 0.406) / 0.225, 1e-5);
  for (int ch = 0; ch < 3; ++ch)
    for (int i = 0; i < S * S; ++i) ASSERT_NEAR(out[ch * S * S + i], Normalized(c, ch, px[i * 3 + ch]), 1e-5);
}

TEST(PreprocessFrameTest, HonoursRowStride) {
  const io::EncoderConfig c = Config();
  const int S = c.image_size, stride = S * 3 + 17;
  const std::vector<uint8_t> packed = RandomPixels(S, S, 3);
  std::vector<uint8_t> padded(static_cast<size_t>(S) * stride, 200);  // padding bytes must be skipped
  for (int y = 0; y < S; ++y)
    for (int i = 0; i < S * 3; ++i) padded[y * stride + i] = packed[y * S * 3 + i];
  std::vector<float> a(3 * S * S), b(3 * S * S);
  ASSERT_TRUE(PreprocessFrame(c, {packed.data(), S, S, 3, 0}, a.data()).ok());
  ASSERT_TRUE(PreprocessFrame(c, {padded.data(), S, S, 3, stride}, b.data()).ok());
  EXPECT_EQ(a, b);
}

TEST(PreprocessFrameTest, ResizesAConstantFrameToAConstant) {
  const io::EncoderConfig c = Config();
  const int S = c.image_size, h = 30, w = 47;
  std::vector<uint8_t> px(static_cast<size_t>(h) * w * 3);
  for (int i = 0; i < h * w; ++i) px[i * 3] = 20, px[i * 3 + 1] = 90, px[i * 3 + 2] = 240;
  std::vector<float> out(3 * S * S);
  ASSERT_TRUE(PreprocessFrame(c, {px.data(), h, w, 3, 0}, out.data()).ok());
  const uint8_t v[3] = {20, 90, 240};
  for (int ch = 0; ch < 3; ++ch)
    for (int i = 0; i < S * S; ++i) ASSERT_NEAR(out[ch * S * S + i], Normalized(c, ch, v[ch]), 1e-5);
}

TEST(PreprocessFrameTest, HalvingAveragesTwoByTwoBlocks) {
  // Bilinear with align_corners=False at scale 2 samples source 2y + 0.5: the mean of each 2x2 block,
  // after normalization (normalize-then-resize, as the reference does).
  const io::EncoderConfig c = Config();
  const int S = c.image_size, big = 2 * S;
  const std::vector<uint8_t> px = RandomPixels(big, big, 4);
  std::vector<float> out(3 * S * S);
  ASSERT_TRUE(PreprocessFrame(c, {px.data(), big, big, 3, 0}, out.data()).ok());
  for (int ch = 0; ch < 3; ++ch) {
    for (int y = 0; y < S; ++y) {
      for (int x = 0; x < S; ++x) {
        double sum = 0;
        for (int dy = 0; dy < 2; ++dy)
          for (int dx = 0; dx < 2; ++dx)
            sum += Normalized(c, ch, px[((2 * y + dy) * big + 2 * x + dx) * 3 + ch]);
        ASSERT_NEAR(out[(ch * S + y) * S + x], sum / 4, 1e-5)
            << "channel " << ch << " (" << y << ", " << x << ")";
      }
    }
  }
}

}  // namespace
}  // namespace sparseplan
