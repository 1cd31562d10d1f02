#include "train/grouped_mask.h"

#include <algorithm>
#include <numeric>
#include <random>

namespace sparseplan::train {

std::vector<int32_t> SampleTwoGroups(int P, uint64_t seed) {
  std::mt19937_64 rng(seed);
  const int max_second = std::max(1, P / 2);
  const int n = 1 + static_cast<int>(rng() % static_cast<uint64_t>(max_second));
  std::vector<int32_t> order(P);
  std::iota(order.begin(), order.end(), 0);
  // Partial Fisher-Yates: the first n entries are a uniform n-subset.
  for (int i = 0; i < n; ++i) {
    const int j = i + static_cast<int>(rng() % static_cast<uint64_t>(P - i));
    std::swap(order[i], order[j]);
  }
  std::vector<int32_t> groups(P, 0);
  for (int i = 0; i < n; ++i) groups[order[i]] = 1;
  return groups;
}

torch::Tensor AttentionMask(int frames, int tokens_per_frame, const std::vector<int32_t>& groups) {
  const int64_t S = tokens_per_frame, N = static_cast<int64_t>(frames) * S;
  torch::Tensor frame = torch::arange(N, torch::kLong).div(S, "floor");
  torch::Tensor allowed = frame.unsqueeze(1) >= frame.unsqueeze(0);  // query frame >= key frame
  if (!groups.empty()) {
    torch::Tensor g =
        torch::from_blob(const_cast<int32_t*>(groups.data()), {S}, torch::kInt32).to(torch::kLong);
    torch::Tensor per_token = g.repeat({frames});
    allowed = allowed & (per_token.unsqueeze(1) == per_token.unsqueeze(0));
  }
  return allowed;
}

}  // namespace sparseplan::train
