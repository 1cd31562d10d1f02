// Resampling: bicubic is the identity at unit scale, keeps constants, and uses PyTorch's A = -0.75 taps with
// border clamping; bilinear (align_corners=False) keeps constants and reproduces linear ramps exactly.
#include "core/ops/interpolate.h"

#include <cmath>
#include <vector>

#include "core/ops/rng.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

std::vector<float> RandomVector(size_t n, uint64_t seed) {
  Rng rng(seed);
  std::vector<float> v(n);
  for (float& x : v) x = static_cast<float>(rng.Uniform() * 2.0 - 1.0);
  return v;
}

TEST(BicubicResizeTest, IdentityAtUnitScale) {
  const int h = 6, w = 5, c = 3;
  const std::vector<float> src = RandomVector(h * w * c, 31);
  std::vector<float> dst(src.size(), 99.0f);
  BicubicResizeHWC(src.data(), h, w, c, dst.data(), h, w, 1.0, 1.0);
  for (size_t i = 0; i < src.size(); ++i) EXPECT_NEAR(dst[i], src[i], 1e-6) << i;
}

TEST(BicubicResizeTest, ConstantGridStaysConstant) {
  const int in_h = 5, in_w = 4, c = 2, out_h = 9, out_w = 7;
  std::vector<float> src(in_h * in_w * c);
  for (int i = 0; i < in_h * in_w; ++i) src[i * c] = 1.5f, src[i * c + 1] = -0.25f;
  std::vector<float> dst(out_h * out_w * c);
  // Both the size mode and DINO's offset mode (inv_scale = g / (G + 0.1)).
  for (double inv : {static_cast<double>(in_h) / out_h, in_h / (out_h + 0.1)}) {
    BicubicResizeHWC(src.data(), in_h, in_w, c, dst.data(), out_h, out_w, inv,
                     static_cast<double>(in_w) / out_w);
    for (int i = 0; i < out_h * out_w; ++i) {
      ASSERT_NEAR(dst[i * c], 1.5f, 1e-5) << i;
      ASSERT_NEAR(dst[i * c + 1], -0.25f, 1e-5) << i;
    }
  }
}

TEST(BicubicResizeTest, HalvingUsesKeysCubicWeights) {
  // At inv_scale 2 every destination sample sits half way between two sources (t = 0.5), where the A = -0.75
  // kernel gives weights (-0.09375, 0.59375, 0.59375, -0.09375); taps beyond the border clamp to the edge.
  const int in_w = 8, out_w = 4;
  const std::vector<float> src = RandomVector(in_w, 32);  // one row, one channel
  std::vector<float> dst(out_w);
  BicubicResizeHWC(src.data(), 1, in_w, 1, dst.data(), 1, out_w, 1.0, 2.0);
  const double far = -0.09375, near = 0.59375;
  // dst 1 -> source 2.5: taps 1, 2, 3, 4.
  EXPECT_NEAR(dst[1], far * src[1] + near * (src[2] + src[3]) + far * src[4], 1e-6);
  // dst 0 -> source 0.5: taps -1 (clamped to 0), 0, 1, 2.
  EXPECT_NEAR(dst[0], (far + near) * src[0] + near * src[1] + far * src[2], 1e-6);
  // dst 3 -> source 6.5: taps 5, 6, 7, 8 (clamped to 7).
  EXPECT_NEAR(dst[3], far * src[5] + near * src[6] + (near + far) * src[7], 1e-6);
}

TEST(BicubicResizeTest, ChannelsAreIndependent) {
  const int in = 4, out = 6, c = 3;
  const std::vector<float> src = RandomVector(in * in * c, 33);
  std::vector<float> all(out * out * c);
  BicubicResizeHWC(src.data(), in, in, c, all.data(), out, out, 4.0 / 6.0, 4.0 / 6.0);
  for (int ch = 0; ch < c; ++ch) {
    std::vector<float> one(in * in), one_out(out * out);
    for (int i = 0; i < in * in; ++i) one[i] = src[i * c + ch];
    BicubicResizeHWC(one.data(), in, in, 1, one_out.data(), out, out, 4.0 / 6.0, 4.0 / 6.0);
    for (int i = 0; i < out * out; ++i) ASSERT_FLOAT_EQ(all[i * c + ch], one_out[i]);
  }
}

TEST(BilinearResizeTest, ConstantImageStaysConstant) {
  const int c = 3, in_h = 7, in_w = 11;
  std::vector<float> src(c * in_h * in_w);
  for (int ch = 0; ch < c; ++ch)
    for (int i = 0; i < in_h * in_w; ++i) src[ch * in_h * in_w + i] = 0.3f * (ch + 1);
  for (auto [out_h, out_w] : {std::pair{3, 5}, std::pair{16, 9}}) {
    std::vector<float> dst(c * out_h * out_w);
    BilinearResizeCHW(src.data(), c, in_h, in_w, dst.data(), out_h, out_w);
    for (int ch = 0; ch < c; ++ch)
      for (int i = 0; i < out_h * out_w; ++i) ASSERT_NEAR(dst[ch * out_h * out_w + i], 0.3f * (ch + 1), 1e-6);
  }
}

// v(y, x) = 2x + 3y + 10c: bilinear interpolation reproduces it exactly at any unclamped source coordinate.
float Ramp(int c, double y, double x) { return static_cast<float>(2.0 * x + 3.0 * y + 10.0 * c); }

TEST(BilinearResizeTest, LinearRampMatchesAnalyticValueInside) {
  const int c = 2;
  for (auto [in_h, in_w, out_h, out_w] : {std::tuple{8, 8, 16, 16}, std::tuple{16, 12, 5, 7}}) {
    std::vector<float> src(c * in_h * in_w);
    for (int ch = 0; ch < c; ++ch)
      for (int y = 0; y < in_h; ++y)
        for (int x = 0; x < in_w; ++x) src[(ch * in_h + y) * in_w + x] = Ramp(ch, y, x);
    std::vector<float> dst(c * out_h * out_w);
    BilinearResizeCHW(src.data(), c, in_h, in_w, dst.data(), out_h, out_w);
    const double sy = static_cast<double>(in_h) / out_h, sx = static_cast<double>(in_w) / out_w;
    int checked = 0;
    for (int ch = 0; ch < c; ++ch) {
      for (int y = 0; y < out_h; ++y) {
        for (int x = 0; x < out_w; ++x) {
          const double ry = (y + 0.5) * sy - 0.5, rx = (x + 0.5) * sx - 0.5;  // align_corners=False
          if (ry < 0 || rx < 0 || ry > in_h - 1 || rx > in_w - 1) continue;   // border pixels clamp
          ASSERT_NEAR(dst[(ch * out_h + y) * out_w + x], Ramp(ch, ry, rx), 1e-4)
              << in_h << "x" << in_w << " -> " << out_h << "x" << out_w << " at (" << y << ", " << x << ")";
          ++checked;
        }
      }
    }
    EXPECT_GT(checked, c * (out_h - 2) * (out_w - 2) / 2);
  }
}

TEST(BilinearResizeTest, UpsamplingClampsAtTheBorder) {
  // 8 -> 16: destination 0 maps to source -0.25, which PyTorch clamps to 0 (the edge value).
  const int in = 8, out = 16;
  std::vector<float> src(in * in);
  for (int y = 0; y < in; ++y)
    for (int x = 0; x < in; ++x) src[y * in + x] = Ramp(0, y, x);
  std::vector<float> dst(out * out);
  BilinearResizeCHW(src.data(), 1, in, in, dst.data(), out, out);
  EXPECT_NEAR(dst[0], src[0], 1e-6);
  EXPECT_NEAR(dst[out * out - 1], src[in * in - 1], 1e-6);
}

TEST(BilinearResizeTest, SameSizeIsIdentity) {
  const int c = 3, h = 5, w = 6;
  const std::vector<float> src = RandomVector(c * h * w, 34);
  std::vector<float> dst(src.size());
  BilinearResizeCHW(src.data(), c, h, w, dst.data(), h, w);
  for (size_t i = 0; i < src.size(); ++i) EXPECT_FLOAT_EQ(dst[i], src[i]);
}

}  // namespace
}  // namespace sparseplan
