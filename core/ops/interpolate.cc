#include "core/ops/interpolate.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace sparseplan {
namespace {

constexpr double kCubicA = -0.75;

double CubicNear(double x) { return ((kCubicA + 2) * x - (kCubicA + 3)) * x * x + 1; }  // |x| <= 1
double CubicFar(double x) {
  return ((kCubicA * x - 5 * kCubicA) * x + 8 * kCubicA) * x - 4 * kCubicA;
}  // 1 < |x| < 2

struct CubicTaps {
  int index[4];
  double weight[4];
};

CubicTaps ComputeCubicTaps(int dst, int in_size, double inv_scale) {
  const double real = inv_scale * (dst + 0.5) - 0.5;
  const int base = static_cast<int>(std::floor(real));
  const double t = real - base;
  CubicTaps taps;
  taps.weight[0] = CubicFar(t + 1.0);
  taps.weight[1] = CubicNear(t);
  taps.weight[2] = CubicNear(1.0 - t);
  taps.weight[3] = CubicFar(2.0 - t);
  for (int k = 0; k < 4; ++k) taps.index[k] = std::clamp(base - 1 + k, 0, in_size - 1);
  return taps;
}

}  // namespace

void BicubicResizeHWC(const float* src, int in_h, int in_w, int channels, float* dst, int out_h, int out_w,
                      double inv_scale_y, double inv_scale_x) {
  std::vector<double> acc(channels);
  for (int oy = 0; oy < out_h; ++oy) {
    const CubicTaps ty = ComputeCubicTaps(oy, in_h, inv_scale_y);
    for (int ox = 0; ox < out_w; ++ox) {
      const CubicTaps tx = ComputeCubicTaps(ox, in_w, inv_scale_x);
      std::fill(acc.begin(), acc.end(), 0.0);
      for (int ky = 0; ky < 4; ++ky) {
        for (int kx = 0; kx < 4; ++kx) {
          const double w = ty.weight[ky] * tx.weight[kx];
          const float* s = src + (static_cast<int64_t>(ty.index[ky]) * in_w + tx.index[kx]) * channels;
          for (int c = 0; c < channels; ++c) acc[c] += w * s[c];
        }
      }
      float* d = dst + (static_cast<int64_t>(oy) * out_w + ox) * channels;
      for (int c = 0; c < channels; ++c) d[c] = static_cast<float>(acc[c]);
    }
  }
}

void BilinearResizeCHW(const float* src, int channels, int in_h, int in_w, float* dst, int out_h, int out_w) {
  auto taps = [](int dst_i, int in_size, int out_size, int* i0, int* i1, float* l1) {
    const float scale = static_cast<float>(in_size) / static_cast<float>(out_size);
    const float real = std::max(scale * (dst_i + 0.5f) - 0.5f, 0.0f);
    *i0 = std::min(static_cast<int>(real), in_size - 1);
    *i1 = *i0 + (*i0 < in_size - 1 ? 1 : 0);
    *l1 = real - static_cast<float>(*i0);
  };
  for (int oy = 0; oy < out_h; ++oy) {
    int y0, y1;
    float ly;
    taps(oy, in_h, out_h, &y0, &y1, &ly);
    for (int ox = 0; ox < out_w; ++ox) {
      int x0, x1;
      float lx;
      taps(ox, in_w, out_w, &x0, &x1, &lx);
      for (int c = 0; c < channels; ++c) {
        const float* p = src + static_cast<int64_t>(c) * in_h * in_w;
        const float v = (1 - ly) * ((1 - lx) * p[y0 * in_w + x0] + lx * p[y0 * in_w + x1]) +
                        ly * ((1 - lx) * p[y1 * in_w + x0] + lx * p[y1 * in_w + x1]);
        dst[(static_cast<int64_t>(c) * out_h + oy) * out_w + ox] = v;
      }
    }
  }
}

}  // namespace sparseplan
