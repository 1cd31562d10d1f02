#include "core/ops/norm.h"

#include <algorithm>
#include <cmath>

namespace sparseplan {

namespace {

constexpr int64_t kLanes = 16;

// sum over i < d of term(v[i]), in kLanes independent partial sums (then those in order): a fixed order,
// so results never depend on the thread, and one the compiler can vectorize; a single running float sum
// cannot be reordered without -ffast-math, and its dependency chain made the row statistics most of
// LayerNorm's time.
template <typename Term>
float LaneSum(const float* v, int64_t d, Term term) {
  float acc[kLanes] = {};
  int64_t i = 0;
  for (; i + kLanes <= d; i += kLanes)
    for (int64_t l = 0; l < kLanes; ++l) acc[l] += term(v[i + l]);
  for (int64_t l = 0; i < d; ++i, ++l) acc[l] += term(v[i]);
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
    const float mean = LaneSum(xr, d, [](float v) { return v; }) / static_cast<float>(d);
    const float var = LaneSum(xr, d, [mean](float v) {
      const float c = v - mean;
      return c * c;
    });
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
