// Action and proprio inputs: normalization with the dataset statistics and the linear embedders
// (Conv1d with kernel 1 in the reference code) that produce the token's proprio/action slices.
#ifndef SPARSEPLAN_CORE_MODEL_EMBEDDERS_H_
#define SPARSEPLAN_CORE_MODEL_EMBEDDERS_H_

#include <cstdint>

#include "core/io/model_bundle.h"

namespace sparseplan {

// out[i] = (raw[i] - mean[i % dim]) / std[i % dim] for i in [0, n): works for stacked vectors
// (frameskip actions, dim innermost). out may equal raw.
void NormalizeVectors(const io::VectorInputConfig& config, const float* raw, int64_t n, float* out);
// The inverse: out[i] = norm[i] * std + mean.
void DenormalizeVectors(const io::VectorInputConfig& config, const float* norm, int64_t n, float* out);

// out (count, w.out) with row stride ld_out = x (count, w.in) W^T + b. Single-threaded: these are tiny.
void EmbedVectors(const io::LinearWeights& w, const float* x, int64_t count, float* out, int64_t ld_out);

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_MODEL_EMBEDDERS_H_
