// LayerNorm over the last axis of row-major rows.
#ifndef SPARSEPLAN_CORE_OPS_NORM_H_
#define SPARSEPLAN_CORE_OPS_NORM_H_

#include <cstdint>

#include "core/io/model_bundle.h"
#include "core/ops/compute_pool.h"

namespace sparseplan {

// y[r] = (x[r] - mean) / sqrt(var + eps) * gamma + beta for r in [0, m), width = gamma.size().
// x and y have row stride ld; y may equal x.
void LayerNormRows(const float* x, int64_t m, int64_t ld, const io::NormWeights& w, float eps, float* y);

// Parallel over fixed row blocks.
void LayerNorm(ComputePool& pool, const float* x, int64_t m, int64_t ld, const io::NormWeights& w, float eps,
               float* y);

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_OPS_NORM_H_
