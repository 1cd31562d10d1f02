// Dense layers: y = x W^T + b over row-major buffers, the engine's GEMM entry point.
#ifndef SPARSEPLAN_CORE_OPS_LINEAR_H_
#define SPARSEPLAN_CORE_OPS_LINEAR_H_

#include <cstdint>

#include "core/io/model_bundle.h"
#include "core/ops/compute_pool.h"

namespace sparseplan {

enum class Epilogue {
  kStore,       // y = x W^T + b
  kAccumulate,  // y += x W^T + b (fused residual add)
  kGelu,        // y = gelu(x W^T + b), exact erf GELU
};

// Rows per task: fixed, so the split never depends on the thread count (determinism).
inline constexpr int64_t kLinearRowBlock = 96;

// x: (M, W.in) with row stride ldx; y: (M, W.out) with row stride ldy. x and y must not overlap.
// Runs on `pool`, blocking until done.
void Linear(ComputePool& pool, const float* x, int64_t m, int64_t ldx, const io::LinearWeights& w, float* y,
            int64_t ldy, Epilogue epilogue = Epilogue::kStore);

// Single-threaded version over one block of rows (used inside other parallel loops).
void LinearRows(const float* x, int64_t m, int64_t ldx, const io::LinearWeights& w, float* y, int64_t ldy,
                Epilogue epilogue);

// In-place exact GELU: v = 0.5 v (1 + erf(v / sqrt 2)).
void GeluInPlace(float* v, int64_t n);

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_OPS_LINEAR_H_
