#include "core/model/embedders.h"

namespace sparseplan {

void NormalizeVectors(const io::VectorInputConfig& config, const float* raw, int64_t n, float* out) {
  const int64_t dim = config.dim;
  for (int64_t i = 0; i < n; ++i) out[i] = (raw[i] - config.mean[i % dim]) / config.std[i % dim];
}

void DenormalizeVectors(const io::VectorInputConfig& config, const float* norm, int64_t n, float* out) {
  const int64_t dim = config.dim;
  for (int64_t i = 0; i < n; ++i) out[i] = norm[i] * config.std[i % dim] + config.mean[i % dim];
}

void EmbedVectors(const io::LinearWeights& w, const float* x, int64_t count, float* out, int64_t ld_out) {
  for (int64_t r = 0; r < count; ++r) {
    const float* xr = x + r * w.in;
    float* yr = out + r * ld_out;
    for (int o = 0; o < w.out; ++o) {
      const float* wo = w.w.data() + static_cast<int64_t>(o) * w.in;
      float acc = w.b.empty() ? 0.0f : w.b[o];
      for (int k = 0; k < w.in; ++k) acc += wo[k] * xr[k];
      yr[o] = acc;
    }
  }
}

}  // namespace sparseplan
