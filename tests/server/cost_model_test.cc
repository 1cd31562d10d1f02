// CostModel's chunk correction (the slow tail of recent chunk calls) and FitLatencyBudget, the drop ratio
// and CEM iterations a budgeted request runs with, on uncalibrated cost models whose predictions are
// known in closed form.
#include "server/cost_model.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "core/imagine/token_subset.h"

namespace sparseplan::server {
namespace {

TEST(CostModelTest, ChunksAreSizedByTheSlowTailNotTheMean) {
  CostModel cost(3, 0.0, 1e-6, 0.0);
  // Before enough chunk calls: the mean correction.
  for (int i = 0; i < CostModel::kMinChunkSamples - 1; ++i) cost.ObserveChunk(1.0, 3.0);
  EXPECT_DOUBLE_EQ(cost.chunk_correction(), cost.correction());
  // 20 calls per block: 18 at the predicted time, one 1.5x and one 2x slower. The 99th percentile of
  // the 60 (the slowest) is a 2x call, while the mean ratio is 1.075.
  CostModel tail(3, 0.0, 1e-6, 0.0);
  for (int block = 0; block < 3; ++block) {
    for (int i = 0; i < 20; ++i) {
      const double measured = i == 5 ? 1.5 : i == 11 ? 2.0 : 1.0;
      tail.Observe(1.0, measured);
      tail.ObserveChunk(1.0, measured);
    }
  }
  EXPECT_NEAR(tail.chunk_correction(), 2.0, 1e-12);
  // Only the last kChunkWindow calls count: after 64 calls at 1.2x the tail is 1.2.
  for (int i = 0; i < CostModel::kChunkWindow; ++i) tail.ObserveChunk(1.0, 1.2);
  EXPECT_NEAR(tail.chunk_correction(), std::max(1.2, tail.correction()), 1e-12);
  // Never below the mean correction.
  CostModel fast(3, 0.0, 1e-6, 0.0);
  for (int i = 0; i < 20; ++i) fast.Observe(1.0, 2.0);
  for (int i = 0; i < 20; ++i) fast.ObserveChunk(1.0, 0.5);
  EXPECT_DOUBLE_EQ(fast.chunk_correction(), fast.correction());
}

// A CEM request of 100 x 5 over 64 tokens and 3 observed frames, 10 iterations, alone on the server.
BudgetedWork Cem() {
  BudgetedWork w;
  w.candidates = 100;
  w.horizon = 5;
  w.jobs = 10;
  w.tokens = 64;
  w.history_frames = 3;
  return w;
}

double PerJob(const CostModel& cost, const BudgetedWork& w, float drop) {
  return cost.PredictSeconds({w.candidates, w.horizon, KeptCount(w.tokens, drop), w.history_frames});
}

const auto kAlone = [](double own) { return own; };

TEST(FitLatencyBudgetTest, TheSmallestDropRatioWhoseWholeSearchFits) {
  const CostModel cost(3, 1e-3, 1e-7, 1e-9);
  const BudgetedWork w = Cem();
  // Generous: every token, every iteration.
  BudgetChoice c = FitLatencyBudget(cost, kAlone, 10 * PerJob(cost, w, 0.0f) * 1.01, w);
  EXPECT_EQ(c.drop_ratio, 0.0f);
  EXPECT_EQ(c.iterations, 10);
  // Between 30% and 20%: 0.3, all iterations.
  const double budget = 10 * (PerJob(cost, w, 0.2f) + PerJob(cost, w, 0.3f)) / 2;
  ASSERT_GT(10 * PerJob(cost, w, 0.2f), budget);
  c = FitLatencyBudget(cost, kAlone, budget, w);
  EXPECT_FLOAT_EQ(c.drop_ratio, 0.3f);
  EXPECT_EQ(c.iterations, 10);
}

TEST(FitLatencyBudgetTest, FewerIterationsAtSeventyPercentThenTheSparsestRatio) {
  const CostModel cost(3, 1e-3, 1e-7, 1e-9);
  const BudgetedWork w = Cem();
  const double at7 = PerJob(cost, w, 0.7f), at9 = PerJob(cost, w, 0.9f);
  // Five iterations fit at 0.7: 0.7 with 5.
  BudgetChoice c = FitLatencyBudget(cost, kAlone, 5.5 * at7, w);
  EXPECT_FLOAT_EQ(c.drop_ratio, 0.7f);
  EXPECT_EQ(c.iterations, 5);
  // Two fit at 0.7 (fewer than kBudgetMinIterations): 0.9 with as many as fit there, at least 1.
  c = FitLatencyBudget(cost, kAlone, 2.5 * at7, w);
  EXPECT_FLOAT_EQ(c.drop_ratio, 0.9f);
  EXPECT_EQ(c.iterations, std::clamp(static_cast<int>(2.5 * at7 / at9), 1, 10));
  c = FitLatencyBudget(cost, kAlone, 1e-9, w);
  EXPECT_FLOAT_EQ(c.drop_ratio, 0.9f);
  EXPECT_EQ(c.iterations, 1);
}

TEST(FitLatencyBudgetTest, TheQueueAheadCounts) {
  const CostModel cost(3, 1e-3, 1e-7, 1e-9);
  const BudgetedWork w = Cem();
  const double budget = 10 * PerJob(cost, w, 0.0f) * 1.01;
  // Alone it fits at 0%; behind a queue of one whole all-token search it does not.
  const double queue = 10 * PerJob(cost, w, 0.0f);
  const BudgetChoice c = FitLatencyBudget(
      cost, [&](double own) { return queue + own; }, budget, w);
  EXPECT_GT(c.drop_ratio, 0.0f);
}

TEST(FitLatencyBudgetTest, RankingOnlyDropsAndTheFullSelectorOnlyCutsIterations) {
  const CostModel cost(3, 1e-3, 1e-7, 1e-9);
  BudgetedWork ranking = Cem();
  ranking.jobs = 1;
  ranking.ranking = true;
  BudgetChoice c = FitLatencyBudget(cost, kAlone, 1e-9, ranking);
  EXPECT_FLOAT_EQ(c.drop_ratio, 0.9f);
  EXPECT_EQ(c.iterations, 1);
  BudgetedWork full = Cem();
  full.full_selector = true;
  const double at0 = PerJob(cost, full, 0.0f);
  c = FitLatencyBudget(cost, kAlone, 2.5 * at0, full);
  EXPECT_EQ(c.drop_ratio, 0.0f);
  EXPECT_EQ(c.iterations, 2);  // below kBudgetMinIterations: the full selector has nothing else to give
  c = FitLatencyBudget(cost, kAlone, 1e-9, full);
  EXPECT_EQ(c.drop_ratio, 0.0f);
  EXPECT_EQ(c.iterations, 1);
}

}  // namespace
}  // namespace sparseplan::server
