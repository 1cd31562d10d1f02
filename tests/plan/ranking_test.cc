// Ranking: StableArgsort orders ascending with ties by index; RankCandidates returns the rollout costs of
// each candidate in input order and the order that sorts them, and rejects bad candidates naming the field.
#include "core/plan/ranking.h"

#include <algorithm>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "core/model/rollout.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"
#include "core/ops/rng.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

std::string Message(const absl::Status& s) { return std::string(s.message()); }

TEST(StableArgsortTest, SortsAscendingWithTiesByIndex) {
  const std::vector<float> costs = {3.0f, 1.0f, 2.0f, 1.0f, 3.0f, 0.0f, 1.0f};
  EXPECT_THAT(StableArgsort(costs), ElementsAre(5, 1, 3, 6, 2, 0, 4));
  EXPECT_TRUE(StableArgsort({}).empty());
  const std::vector<float> one = {7.0f};
  EXPECT_THAT(StableArgsort(one), ElementsAre(0));
  const std::vector<float> equal(5, 2.0f);
  EXPECT_THAT(StableArgsort(equal), ElementsAre(0, 1, 2, 3, 4));
  const std::vector<float> negative = {-1.0f, -5.0f, 0.5f};
  EXPECT_THAT(StableArgsort(negative), ElementsAre(1, 0, 2));
}

TEST(StableArgsortTest, KeepsIndexOrderWithinTiesOnLongInputs) {
  // Long enough that an unstable sort (introsort beyond its insertion-sort cutoff) would reorder ties.
  Rng rng(3);
  std::vector<float> costs(300);
  for (float& c : costs) c = static_cast<float>(rng.UniformInt(4));
  const std::vector<int> order = StableArgsort(costs);
  ASSERT_EQ(order.size(), costs.size());
  for (size_t i = 1; i < order.size(); ++i) {
    ASSERT_LE(costs[order[i - 1]], costs[order[i]]) << i;
    if (costs[order[i - 1]] == costs[order[i]]) {
      ASSERT_LT(order[i - 1], order[i]) << "tie broken out of index order at " << i;
    }
  }
}

class RankCandidatesTest : public testing::Test {
 protected:
  void SetUp() override {
    auto wm = WorldModel::Create(io::MakeRandomModelBundle(io::SmallConfig(), 51));
    ASSERT_TRUE(wm.ok()) << wm.status();
    model_ = std::move(*wm);
    Rng rng(52);
    const int P = model_->num_patches(), E = model_->visual_width();
    auto fill = [&](std::vector<float>& v, size_t n) {
      v.resize(n);
      for (float& x : v) x = static_cast<float>(rng.Normal());
    };
    fill(visual_, static_cast<size_t>(P) * E);
    fill(proprio_, 4);
    fill(goal_visual_, static_cast<size_t>(P) * E);
    fill(goal_proprio_, 4);
    fill(candidates_, static_cast<size_t>(kK) * kH * model_->step_action_dim());
    for (int i = 1; i < P; i += 2) subset_.push_back(i);
  }

  RolloutContext Context() const {
    return {1, visual_.data(), proprio_.data(), nullptr, goal_visual_.data(), goal_proprio_.data(), subset_};
  }

  static constexpr int kK = 9, kH = 3;
  std::unique_ptr<WorldModel> model_;
  std::vector<float> visual_, proprio_, goal_visual_, goal_proprio_, candidates_;
  std::vector<int32_t> subset_;
};

TEST_F(RankCandidatesTest, ReturnsRolloutCostsAndTheirSortingOrder) {
  ComputePool pool(2);
  RolloutScratch scratch;
  auto r = RankCandidates(*model_, Context(), kK, kH, candidates_.data(), scratch, pool);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->costs.size(), static_cast<size_t>(kK));
  ASSERT_EQ(r->order.size(), static_cast<size_t>(kK));
  EXPECT_EQ(r->order, StableArgsort(r->costs));
  for (int i = 1; i < kK; ++i) EXPECT_LE(r->costs[r->order[i - 1]], r->costs[r->order[i]]);
  std::vector<int> sorted = r->order;
  std::sort(sorted.begin(), sorted.end());
  for (int i = 0; i < kK; ++i) EXPECT_EQ(sorted[i], i);  // a permutation
  EXPECT_EQ(r->stats.predictor_calls, kH);

  // The costs are the rollout costs of each candidate, in input order.
  std::vector<float> direct(kK);
  RolloutProblem p{Context(), kK, kH, candidates_.data(), direct.data(), nullptr};
  RunRollouts(*model_, std::span<const RolloutProblem>(&p, 1), scratch, pool);
  for (int k = 0; k < kK; ++k) EXPECT_NEAR(r->costs[k], direct[k], 1e-6 * direct[k]) << k;
  EXPECT_NE(r->order, (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8}));  // the random costs are not pre-sorted
}

TEST_F(RankCandidatesTest, ReorderingCandidatesReordersTheRanking) {
  ComputePool pool(1);
  RolloutScratch scratch;
  auto r = RankCandidates(*model_, Context(), kK, kH, candidates_.data(), scratch, pool);
  ASSERT_TRUE(r.ok());
  // Feed the candidates best first: the ranking becomes the identity.
  const int A = model_->step_action_dim();
  std::vector<float> reordered;
  for (int k : r->order)
    reordered.insert(reordered.end(), candidates_.begin() + k * kH * A,
                     candidates_.begin() + (k + 1) * kH * A);
  auto again = RankCandidates(*model_, Context(), kK, kH, reordered.data(), scratch, pool);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->order, (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8}));
  for (int i = 0; i < kK; ++i) EXPECT_NEAR(again->costs[i], r->costs[r->order[i]], 1e-6);
}

TEST_F(RankCandidatesTest, RejectsBadCandidates) {
  ComputePool pool(1);
  RolloutScratch scratch;
  EXPECT_THAT(Message(RankCandidates(*model_, Context(), 0, kH, candidates_.data(), scratch, pool).status()),
              HasSubstr("candidates: need at least one"));
  EXPECT_THAT(Message(RankCandidates(*model_, Context(), kK, 0, candidates_.data(), scratch, pool).status()),
              HasSubstr("horizon"));
  candidates_[(2 * kH + 1) * model_->step_action_dim() + 3] = std::numeric_limits<float>::quiet_NaN();
  auto r = RankCandidates(*model_, Context(), kK, kH, candidates_.data(), scratch, pool);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(r.status()), HasSubstr("candidates[2][1][3]"));
}

}  // namespace
}  // namespace sparseplan
