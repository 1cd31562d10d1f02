#include "core/imagine/token_subset.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace sparseplan {

int KeptCount(int num_patches, float drop_ratio) {
  const int keep = static_cast<int>(std::lround(num_patches * (1.0 - static_cast<double>(drop_ratio))));
  return std::clamp(keep, 1, num_patches);
}

TokenSubset FullSubset(int num_patches) {
  TokenSubset s{num_patches, std::vector<int32_t>(num_patches)};
  std::iota(s.indices.begin(), s.indices.end(), 0);
  return s;
}

TokenSubset RandomSubset(int num_patches, int keep, Rng& rng) {
  std::vector<int32_t> idx(num_patches);
  std::iota(idx.begin(), idx.end(), 0);
  for (int i = 0; i < keep; ++i) {
    const int j = i + static_cast<int>(rng.UniformInt(static_cast<uint64_t>(num_patches - i)));
    std::swap(idx[i], idx[j]);
  }
  idx.resize(keep);
  std::sort(idx.begin(), idx.end());
  return {num_patches, std::move(idx)};
}

}  // namespace sparseplan
