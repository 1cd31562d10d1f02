// Token subsets: KeptCount rounds P * (1 - drop) and never returns 0; FullSubset is 0..P-1; RandomSubset
// draws a sorted, unique subset of the requested size by the documented partial Fisher-Yates, reproducibly.
#include "core/imagine/token_subset.h"

#include <algorithm>
#include <numeric>
#include <set>
#include <utility>
#include <vector>

#include "core/ops/rng.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

void ExpectValid(const TokenSubset& s, int P, int keep) {
  EXPECT_EQ(s.num_patches, P);
  ASSERT_EQ(s.size(), keep);
  for (int i = 0; i < s.size(); ++i) {
    EXPECT_GE(s.indices[i], 0);
    EXPECT_LT(s.indices[i], P);
    if (i > 0) {
      EXPECT_LT(s.indices[i - 1], s.indices[i]) << "not strictly increasing at " << i;
    }
  }
}

TEST(KeptCountTest, RoundsAndNeverReturnsZero) {
  EXPECT_EQ(KeptCount(196, 0.0f), 196);
  EXPECT_EQ(KeptCount(196, 0.5f), 98);
  EXPECT_EQ(KeptCount(196, 0.9f), 20);  // 19.6 rounds up
  EXPECT_EQ(KeptCount(196, 0.75f), 49);
  EXPECT_EQ(KeptCount(64, 0.5f), 32);
  EXPECT_EQ(KeptCount(196, 0.999f), 1);  // 0.196 would round to 0
  EXPECT_EQ(KeptCount(1, 0.9f), 1);
  EXPECT_EQ(KeptCount(196, 13.0f / 14.0f), 14);
}

TEST(TokenSubsetTest, DropRatioAndFullSubset) {
  const TokenSubset full = FullSubset(10);
  ExpectValid(full, 10, 10);
  EXPECT_EQ(full.indices.front(), 0);
  EXPECT_EQ(full.indices.back(), 9);
  EXPECT_FLOAT_EQ(full.drop_ratio(), 0.0f);
  EXPECT_FLOAT_EQ((TokenSubset{196, std::vector<int32_t>(49)}).drop_ratio(), 0.75f);
  EXPECT_FLOAT_EQ(TokenSubset{}.drop_ratio(), 0.0f);
}

TEST(RandomSubsetTest, SortedUniqueOfTheRequestedSize) {
  Rng rng(1);
  for (int keep : {1, 20, 98, 195, 196}) ExpectValid(RandomSubset(196, keep, rng), 196, keep);
}

TEST(RandomSubsetTest, SameSeedSameSubsetNewDrawsDiffer) {
  Rng a(5), b(5);
  const TokenSubset a1 = RandomSubset(196, 98, a), b1 = RandomSubset(196, 98, b);
  EXPECT_EQ(a1.indices, b1.indices);
  const TokenSubset a2 = RandomSubset(196, 98, a);
  EXPECT_NE(a1.indices, a2.indices);
  Rng c(6);
  EXPECT_NE(RandomSubset(196, 98, c).indices, a1.indices);
}

TEST(RandomSubsetTest, FollowsThePartialFisherYatesContract) {
  // The PyTorch reference reproduces this draw order: swap i with i + UniformInt(P - i) for i < keep.
  const int P = 30, keep = 7;
  Rng rng(9), twin(9);
  std::vector<int32_t> idx(P);
  std::iota(idx.begin(), idx.end(), 0);
  for (int i = 0; i < keep; ++i) std::swap(idx[i], idx[i + twin.UniformInt(P - i)]);
  idx.resize(keep);
  std::sort(idx.begin(), idx.end());
  EXPECT_EQ(RandomSubset(P, keep, rng).indices, idx);
  EXPECT_EQ(rng.state(), twin.state());  // exactly keep draws
}

TEST(RandomSubsetTest, EveryPatchIsDrawnAboutEquallyOften) {
  Rng rng(10);
  const int P = 16, keep = 4, trials = 4000;
  std::vector<int> counts(P, 0);
  for (int t = 0; t < trials; ++t)
    for (int32_t i : RandomSubset(P, keep, rng).indices) ++counts[i];
  const double expected = static_cast<double>(trials) * keep / P;  // 1000
  for (int i = 0; i < P; ++i) EXPECT_NEAR(counts[i], expected, 0.15 * expected) << "patch " << i;
}

}  // namespace
}  // namespace sparseplan
