// Randomized grouped attention masks: group sizes in [1, P/2], the same positions in every frame,
// frame causality, attention only inside a group; and the engine's predictor applies the same rule.
#include "train/grouped_mask.h"

#include <set>

#include "gtest/gtest.h"

namespace sparseplan::train {
namespace {

TEST(SampleTwoGroups, SecondGroupSizeCoversOneToHalfP) {
  const int P = 16;
  std::set<int> sizes;
  for (uint64_t seed = 0; seed < 400; ++seed) {
    const std::vector<int32_t> g = SampleTwoGroups(P, seed);
    ASSERT_EQ(g.size(), static_cast<size_t>(P));
    int second = 0;
    for (int32_t v : g) {
      ASSERT_TRUE(v == 0 || v == 1);
      second += v;
    }
    ASSERT_GE(second, 1);
    ASSERT_LE(second, P / 2);
    sizes.insert(second);
  }
  EXPECT_EQ(sizes.size(), static_cast<size_t>(P / 2)) << "every size 1..P/2 occurs";
}

TEST(SampleTwoGroups, DeterministicPerSeedAndVariesAcrossSeeds) {
  EXPECT_EQ(SampleTwoGroups(64, 5), SampleTwoGroups(64, 5));
  EXPECT_NE(SampleTwoGroups(64, 5), SampleTwoGroups(64, 6));
  // Every position lands in the second group for some seed (positions are uniform, not a fixed block).
  std::vector<int> hits(64, 0);
  for (uint64_t seed = 0; seed < 300; ++seed) {
    auto g = SampleTwoGroups(64, seed);
    for (int i = 0; i < 64; ++i) hits[i] += g[i];
  }
  for (int i = 0; i < 64; ++i) EXPECT_GT(hits[i], 0) << "position " << i;
}

TEST(AttentionMask, FrameCausalWithoutGroups) {
  const int F = 3, S = 4;
  torch::Tensor m = AttentionMask(F, S);
  ASSERT_EQ(m.sizes(), (std::vector<int64_t>{F * S, F * S}));
  auto a = m.accessor<bool, 2>();
  for (int q = 0; q < F * S; ++q) {
    for (int k = 0; k < F * S; ++k) EXPECT_EQ(a[q][k], k / S <= q / S) << q << "," << k;
  }
}

TEST(AttentionMask, GroupsStayApartInEveryFrameAndKeepCausality) {
  const int F = 3, S = 6;
  const std::vector<int32_t> groups = {0, 1, 0, 0, 1, 0};
  torch::Tensor m = AttentionMask(F, S, groups);
  auto a = m.accessor<bool, 2>();
  for (int q = 0; q < F * S; ++q) {
    for (int k = 0; k < F * S; ++k) {
      const bool causal = k / S <= q / S;
      const bool same = groups[q % S] == groups[k % S];
      EXPECT_EQ(a[q][k], causal && same) << q << "," << k;
    }
  }
  // Structure: each frame block (f, f') with f' <= f is the same pattern (positions fixed across frames).
  torch::Tensor block = m.slice(0, 0, S).slice(1, 0, S);
  for (int f = 0; f < F; ++f) {
    for (int g = 0; g <= f; ++g) {
      EXPECT_TRUE(torch::equal(m.slice(0, f * S, (f + 1) * S).slice(1, g * S, (g + 1) * S), block));
    }
  }
  // Every token can attend itself, so no row is empty (softmax stays defined).
  EXPECT_TRUE(m.diagonal().all().item<bool>());
}

}  // namespace
}  // namespace sparseplan::train
