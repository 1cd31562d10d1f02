// Attention masks of the predictor: frame-causal blocks, optionally split into two token groups
// (randomized grouped attention, the Sparse Imagination training rule).
//
// Tokens are frame-major: token (f, i) is row f * S + i. Token (f, i) may attend (f', j) iff f' <= f and
// groups[i] == groups[j]. Groups are per patch position, so a position is in the same group in every frame.
#ifndef SPARSEPLAN_TRAIN_GROUPED_MASK_H_
#define SPARSEPLAN_TRAIN_GROUPED_MASK_H_

#include <torch/torch.h>

#include <cstdint>
#include <vector>

namespace sparseplan::train {

// Group ids (P) of one training batch: a count n drawn uniformly from [1, P / 2], then n distinct positions
// drawn uniformly form group 1; the rest are group 0. A pure function of (P, seed). REQUIRES: P >= 2.
std::vector<int32_t> SampleTwoGroups(int P, uint64_t seed);

// The allowed-attention mask (F * S, F * S), bool, true = may attend. `groups` is empty (one group) or has
// S entries.
torch::Tensor AttentionMask(int frames, int tokens_per_frame, const std::vector<int32_t>& groups = {});

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_GROUPED_MASK_H_
