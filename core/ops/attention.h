// Multi-head scaled dot-product attention with the world model's frame-causal block mask.
#ifndef SPARSEPLAN_CORE_OPS_ATTENTION_H_
#define SPARSEPLAN_CORE_OPS_ATTENTION_H_

#include <cstdint>
#include <span>

#include "core/ops/compute_pool.h"

namespace sparseplan {

// One sample of a packed batch: `frames` x `tokens_per_frame` consecutive rows starting at row_offset.
// Token (f, i) attends (f', j) iff f' <= f and, when `groups` is set, groups[i] == groups[j]
// (the two-group mask of randomized grouped attention). frames == 1 is plain full attention.
struct AttentionSample {
  int64_t row_offset = 0;
  int frames = 1;
  int tokens_per_frame = 1;
  const int32_t* groups = nullptr;  // (tokens_per_frame) group ids, or nullptr
};

// qkv: (R, 3*heads*dim_head) rows [q | k | v], head h at columns h*dim_head of each part.
// out: (R, heads*dim_head). row0_probs, when not null, receives per sample the softmax row of token 0
// per head: (num_samples, heads, frames*tokens_per_frame). Parallel over (sample, head) tasks.
void FrameCausalAttention(ComputePool& pool, const float* qkv, int heads, int dim_head,
                          std::span<const AttentionSample> samples, float* out, float* row0_probs = nullptr);

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_OPS_ATTENTION_H_
