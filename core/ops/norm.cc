#include "core/ops/norm.h"

#include <algorithm>
#include <cmath>

namespace sparseplan {

namespace {

// Sums in kLanes independent partial sums (then those in order): a fixed order, so results never depend
// on the thread, and one the compiler can vectorize; a single running float sum cannot be reordered
// without -ffast-math, and its dependency chain made the row statistics most of LayerNorm's time.
constexpr int64_t kLanes = 16;

float SumOf(const float* v, int64_t d) {
  float acc[kLanes] = {};
  int64_t i = 0;
  for (; i + kLanes <= d; i += kLanes)
    for (int64_t l = 0; l < kLanes; ++l) acc[l] += v[i + l];
  for (int64_t l = 0; i < d; ++i, ++l) acc[l] += v[i];
  float sum = 0.0f;
  for (int64_t l = 0; l < kLanes; ++l) sum += acc[l];
  return sum;
}

float CenteredSquares(const float* v, int64_t d, float mean) {
  float acc[kLanes] = {};
  int64_t i = 0;
  for (; i + kLanes <= d; i += kLanes)
    for (int64_t l = 0; l < kLanes; ++l) {
      const float c = v[i + l] - mean;
      acc[l] += c * c;
    }
  for (int64_t l = 0; i < d; ++i, ++l) {
    const float c = v[i] - mean;
    acc[l] += c * c;
  }
  float sum = 0.0f;
  for (int64_t l = 0; l < kLanes; ++l) sum += acc[l];
  return sum;
}

}  // namespace

void LayerNormRows(const float* x, int64_t m, int64_t ld, const io::NormWeights& w, float eps, float* y) {
  const int64_t d = static_cast<int64_t>(w.gamma.size());
  const float* g = w.gamma.data();
  const float* b = w.beta.data();
  for (int64_t r = 0; r < m; ++r) {
    const float* xr = x + r * ld;
    float* yr = y + r * ld;
    // Two passes in float, with the mean removed before squaring, match PyTorch to ~1e-7.
    const float mean = SumOf(xr, d) / static_cast<float>(d);
    const float var = CenteredSquares(xr, d, mean);
    const float inv = 1.0f / std::sqrt(var / static_cast<float>(d) + eps);
    for (int64_t i = 0; i < d; ++i) yr[i] = (xr[i] - mean) * inv * g[i] + b[i];
  }
}

void LayerNorm(ComputePool& pool, const float* x, int64_t m, int64_t ld, const io::NormWeights& w, float eps,
               float* y) {
  constexpr int64_t kBlock = 128;
  const int64_t blocks = (m + kBlock - 1) / kBlock;
  pool.ParallelFor(blocks, [&](int64_t blk) {
    const int64_t r0 = blk * kBlock;
    LayerNormRows(x + r0 * ld, std::min(kBlock, m - r0), ld, w, eps, y + r0 * ld);
  });
}

}  // namespace sparseplan
