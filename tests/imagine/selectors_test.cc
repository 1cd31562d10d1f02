// TokenSelector: each kind's subset rule (full, random, fixed per episode, Latin hypercube over the grid, top
// CLS attention), drop-ratio validation, and the kind names.
#include "core/imagine/selectors.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/imagine/token_subset.h"
#include "core/ops/rng.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

using ::testing::HasSubstr;

std::string Message(const absl::Status& s) { return std::string(s.message()); }

TokenSubset MustSelect(TokenSelector& s, float drop, std::span<const float> attention = {}) {
  auto r = s.Select(drop, attention);
  EXPECT_TRUE(r.ok()) << r.status();
  return r.ok() ? *r : TokenSubset{};
}

void ExpectValid(const TokenSubset& s, int P, int keep) {
  EXPECT_EQ(s.num_patches, P);
  ASSERT_EQ(s.size(), keep);
  for (int i = 1; i < s.size(); ++i) ASSERT_LT(s.indices[i - 1], s.indices[i]);
  EXPECT_GE(s.indices.front(), 0);
  EXPECT_LT(s.indices.back(), P);
}

TEST(ParseSelectorKindTest, RoundTripsEveryKindAndNamesUnknownOnes) {
  for (SelectorKind k : {SelectorKind::kFull, SelectorKind::kRandom, SelectorKind::kFixed, SelectorKind::kLhs,
                         SelectorKind::kAttention}) {
    auto parsed = ParseSelectorKind(SelectorKindName(k));
    ASSERT_TRUE(parsed.ok()) << SelectorKindName(k);
    EXPECT_EQ(*parsed, k);
  }
  EXPECT_STREQ(SelectorKindName(SelectorKind::kLhs), "lhs");
  auto bad = ParseSelectorKind("topk");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(bad.status()), HasSubstr("'topk'"));
  EXPECT_THAT(Message(bad.status()), HasSubstr("full, random, fixed, lhs or attention"));
  EXPECT_FALSE(ParseSelectorKind("Random").ok());
  EXPECT_FALSE(ParseSelectorKind("").ok());
}

TEST(TokenSelectorTest, RejectsDropRatiosOutsideTheUnitInterval) {
  for (SelectorKind k : {SelectorKind::kFull, SelectorKind::kRandom, SelectorKind::kLhs}) {
    TokenSelector s(k, 14, 1);
    for (float drop : {1.0f, 1.5f, -0.1f, std::numeric_limits<float>::quiet_NaN()}) {
      auto r = s.Select(drop);
      EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << drop;
      EXPECT_THAT(Message(r.status()), HasSubstr("drop_ratio"));
    }
  }
}

TEST(TokenSelectorTest, FullIgnoresTheDropRatio) {
  TokenSelector s(SelectorKind::kFull, 14, 1);
  EXPECT_EQ(s.kind(), SelectorKind::kFull);
  for (float drop : {0.0f, 0.5f, 0.9f}) {
    const TokenSubset t = MustSelect(s, drop);
    ExpectValid(t, 196, 196);
  }
}

TEST(TokenSelectorTest, RandomDrawsANewSubsetEachSelect) {
  TokenSelector s(SelectorKind::kRandom, 14, 2), twin(SelectorKind::kRandom, 14, 2);
  const TokenSubset a = MustSelect(s, 0.5f), b = MustSelect(s, 0.5f);
  ExpectValid(a, 196, 98);
  ExpectValid(b, 196, 98);
  EXPECT_NE(a.indices, b.indices);
  EXPECT_EQ(MustSelect(twin, 0.5f).indices, a.indices);  // same seed, same sequence
  ExpectValid(MustSelect(s, 0.9f), 196, 20);
}

TEST(TokenSelectorTest, FixedKeepsItsSubsetUntilResetEpisode) {
  TokenSelector s(SelectorKind::kFixed, 14, 3);
  const TokenSubset first = MustSelect(s, 0.75f);
  ExpectValid(first, 196, 49);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(MustSelect(s, 0.75f).indices, first.indices);
  s.ResetEpisode();
  const TokenSubset next = MustSelect(s, 0.75f);
  ExpectValid(next, 196, 49);
  EXPECT_NE(next.indices, first.indices);
  EXPECT_EQ(MustSelect(s, 0.75f).indices, next.indices);
  // A different drop ratio cannot reuse a subset of the wrong size.
  ExpectValid(MustSelect(s, 0.5f), 196, 98);
}

TEST(TokenSelectorTest, LhsHitsEveryRowAndColumnOnceWhenKeepEqualsGrid) {
  // keep = grid = 14 strata per axis: each patch-grid row and column holds exactly one kept patch.
  for (uint64_t seed = 0; seed < 20; ++seed) {
    TokenSelector s(SelectorKind::kLhs, 14, seed);
    const TokenSubset t = MustSelect(s, 13.0f / 14.0f);
    ExpectValid(t, 196, 14);
    std::vector<int> rows(14, 0), cols(14, 0);
    for (int32_t p : t.indices) ++rows[p / 14], ++cols[p % 14];
    for (int i = 0; i < 14; ++i) {
      EXPECT_EQ(rows[i], 1) << "seed " << seed << " row " << i;
      EXPECT_EQ(cols[i], 1) << "seed " << seed << " column " << i;
    }
  }
}

TEST(TokenSelectorTest, LhsCoversEveryRowStratumWhenKeepExceedsGrid) {
  for (uint64_t seed = 0; seed < 20; ++seed) {
    for (float drop : {0.5f, 0.75f, 0.85f}) {
      TokenSelector s(SelectorKind::kLhs, 14, seed);
      const int keep = KeptCount(196, drop);
      ASSERT_GE(keep, 14);
      const TokenSubset t = MustSelect(s, drop);
      ExpectValid(t, 196, keep);
      std::vector<int> rows(14, 0), cols(14, 0);
      for (int32_t p : t.indices) ++rows[p / 14], ++cols[p % 14];
      for (int i = 0; i < 14; ++i) {
        EXPECT_GE(rows[i], 1) << "seed " << seed << " drop " << drop << " row " << i;
        EXPECT_GE(cols[i], 1) << "seed " << seed << " drop " << drop << " column " << i;
      }
    }
  }
}

TEST(TokenSelectorTest, LhsGivesExactlyKeepUniquePatchesAndVaries) {
  TokenSelector s(SelectorKind::kLhs, 8, 4);
  std::set<std::vector<int32_t>> distinct;
  for (float drop : {0.0f, 0.1f, 0.5f, 0.9f, 0.98f}) {
    const TokenSubset t = MustSelect(s, drop);
    ExpectValid(t, 64, KeptCount(64, drop));
    distinct.insert(t.indices);
  }
  for (int i = 0; i < 5; ++i) distinct.insert(MustSelect(s, 0.5f).indices);
  EXPECT_GE(distinct.size(), 9u);
}

TEST(TokenSelectorTest, AttentionKeepsTheTopScoringPatches) {
  const int grid = 4, P = 16;
  TokenSelector s(SelectorKind::kAttention, grid, 5);
  Rng rng(6);
  std::vector<float> scores(P);
  for (float& v : scores) v = static_cast<float>(rng.Uniform());
  const TokenSubset t = MustSelect(s, 0.75f, scores);  // keep 4
  ExpectValid(t, P, 4);
  const float weakest_kept = [&] {
    float m = 1e9f;
    for (int32_t i : t.indices) m = std::min(m, scores[i]);
    return m;
  }();
  for (int i = 0; i < P; ++i) {
    const bool kept = std::find(t.indices.begin(), t.indices.end(), i) != t.indices.end();
    if (!kept) {
      EXPECT_LT(scores[i], weakest_kept) << "patch " << i << " scores higher than a kept one";
    }
  }
  // Ties keep the lower index; the same scores always give the same subset.
  std::vector<float> flat(P, 0.5f);
  flat[9] = 0.9f;
  EXPECT_EQ(MustSelect(s, 0.75f, flat).indices, (std::vector<int32_t>{0, 1, 2, 9}));
  EXPECT_EQ(MustSelect(s, 0.75f, scores).indices, t.indices);
}

TEST(TokenSelectorTest, AttentionNeedsScoresForEveryPatch) {
  TokenSelector s(SelectorKind::kAttention, 4, 7);
  auto none = s.Select(0.5f);
  EXPECT_EQ(none.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(none.status()), HasSubstr("cls_attention"));
  const std::vector<float> short_scores(15, 1.0f);
  auto wrong = s.Select(0.5f, short_scores);
  EXPECT_THAT(Message(wrong.status()), HasSubstr("needs 16 values, got 15"));
}

}  // namespace
}  // namespace sparseplan
