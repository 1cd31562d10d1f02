// TokenSubset: which patch positions a sparse rollout keeps (the same for every frame and the goal).
#ifndef SPARSEPLAN_CORE_IMAGINE_TOKEN_SUBSET_H_
#define SPARSEPLAN_CORE_IMAGINE_TOKEN_SUBSET_H_

#include <cstdint>
#include <vector>

#include "core/ops/rng.h"

namespace sparseplan {

struct TokenSubset {
  int num_patches = 0;           // P
  std::vector<int32_t> indices;  // (S) strictly increasing, in [0, P)

  int size() const { return static_cast<int>(indices.size()); }
  float drop_ratio() const { return num_patches ? 1.0f - static_cast<float>(size()) / num_patches : 0.0f; }
};

// Number of kept patches for a drop ratio in [0, 1): round(P * (1 - drop)), at least 1.
int KeptCount(int num_patches, float drop_ratio);

// All P patches.
TokenSubset FullSubset(int num_patches);

// S patches drawn uniformly without replacement (partial Fisher-Yates over 0..P-1, then sorted; the
// draw order is part of the contract so the PyTorch reference reproduces it).
TokenSubset RandomSubset(int num_patches, int keep, Rng& rng);

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_IMAGINE_TOKEN_SUBSET_H_
