#include "core/ops/norm.h"

#include <algorithm>
#include <cmath>

namespace sparseplan {

void LayerNormRows(const float* x, int64_t m, int64_t ld, const io::NormWeights& w, float eps, float* y) {
  const int64_t d = static_cast<int64_t>(w.gamma.size());
  const float* g = w.gamma.data();
  const float* b = w.beta.data();
  for (int64_t r = 0; r < m; ++r) {
    const float* xr = x + r * ld;
    float* yr = y + r * ld;
    // Two passes in float, with the mean removed before squaring, match PyTorch to ~1e-7.
    float sum = 0.0f;
    for (int64_t i = 0; i < d; ++i) sum += xr[i];
    const float mean = sum / static_cast<float>(d);
    float var = 0.0f;
    for (int64_t i = 0; i < d; ++i) {
      const float c = xr[i] - mean;
      var += c * c;
    }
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
