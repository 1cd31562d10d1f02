// ActionQueue and the aggregate functions (LeRobot's aggregate_fn table).
#include "client/action_queue.h"

#include <gtest/gtest.h>

namespace sparseplan::client {
namespace {

TEST(AggregateTest, MatchesLeRobotWeights) {
  EXPECT_FLOAT_EQ(Aggregate(AggregateFn::kWeightedAverage, 1.0f, 2.0f), 0.3f * 1 + 0.7f * 2);
  EXPECT_FLOAT_EQ(Aggregate(AggregateFn::kLatestOnly, 1.0f, 2.0f), 2.0f);
  EXPECT_FLOAT_EQ(Aggregate(AggregateFn::kAverage, 1.0f, 2.0f), 1.5f);
  EXPECT_FLOAT_EQ(Aggregate(AggregateFn::kConservative, 1.0f, 2.0f), 0.7f * 1 + 0.3f * 2);
}

TEST(AggregateTest, NamesRoundTripAndUnknownNamesAreErrors) {
  for (AggregateFn fn : {AggregateFn::kWeightedAverage, AggregateFn::kLatestOnly, AggregateFn::kAverage,
                         AggregateFn::kConservative}) {
    auto parsed = ParseAggregateFn(AggregateFnName(fn));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, fn);
  }
  auto bad = ParseAggregateFn("median", "--aggregate");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("--aggregate"), std::string::npos);
  EXPECT_NE(bad.status().message().find("weighted_average"), std::string::npos);
}

TEST(ActionQueueTest, PopsInTimestepOrderAndUnderrunsWhenEmpty) {
  ActionQueue q(2, AggregateFn::kLatestOnly);
  const std::vector<float> chunk = {1, 10, 2, 20, 3, 30};  // timesteps 0, 1, 2
  MergeStats s = q.Merge(0, chunk);
  EXPECT_EQ(s.added, 3);
  EXPECT_EQ(q.size(), 3);
  EXPECT_EQ(q.PopNext(), (std::vector<float>{1, 10}));
  EXPECT_EQ(q.PopNext(), (std::vector<float>{2, 20}));
  EXPECT_EQ(q.PopNext(), (std::vector<float>{3, 30}));
  EXPECT_EQ(q.PopNext(), std::nullopt);  // underrun: timestep 3 had nothing
  EXPECT_EQ(q.next_timestep(), 4);
  EXPECT_TRUE(q.empty());
}

TEST(ActionQueueTest, RowsBeforeTheNextTimestepAreStale) {
  ActionQueue q(1, AggregateFn::kLatestOnly);
  q.Merge(0, std::vector<float>{0, 1, 2, 3});
  q.PopNext();
  q.PopNext();  // 0 and 1 executed
  // A chunk numbered from observation 1: its rows for 1 is stale.
  MergeStats s = q.Merge(1, std::vector<float>{11, 12, 13, 14});
  EXPECT_EQ(s.stale, 1);
  EXPECT_EQ(s.merged, 2);  // 2, 3
  EXPECT_EQ(s.added, 1);   // 4
  EXPECT_EQ(q.size(), 3);
  EXPECT_EQ(q.PopNext(), (std::vector<float>{12}));
}

TEST(ActionQueueTest, EachAggregateMergesOverlaps) {
  for (AggregateFn fn : {AggregateFn::kWeightedAverage, AggregateFn::kLatestOnly, AggregateFn::kAverage,
                         AggregateFn::kConservative}) {
    ActionQueue q(2, fn);
    q.Merge(0, std::vector<float>{1, -1, 1, -1});
    q.Merge(1, std::vector<float>{3, 5, 7, 9});  // overlaps timestep 1, adds 2
    q.PopNext();
    auto merged = q.PopNext();
    ASSERT_TRUE(merged.has_value());
    EXPECT_FLOAT_EQ((*merged)[0], Aggregate(fn, 1, 3)) << AggregateFnName(fn);
    EXPECT_FLOAT_EQ((*merged)[1], Aggregate(fn, -1, 5)) << AggregateFnName(fn);
    EXPECT_EQ(q.PopNext(), (std::vector<float>{7, 9})) << AggregateFnName(fn);
  }
}

TEST(ActionQueueTest, QueuedActionsPastAShorterChunkStay) {
  ActionQueue q(1, AggregateFn::kLatestOnly);
  q.Merge(0, std::vector<float>{0, 1, 2, 3, 4});
  q.Merge(0, std::vector<float>{9, 9});
  EXPECT_EQ(q.size(), 5);
  EXPECT_EQ(*q.Find(1), std::vector<float>{9});
  EXPECT_EQ(*q.Find(4), std::vector<float>{4});
  EXPECT_EQ(q.Find(5), nullptr);
}

TEST(ActionQueueTest, HeadIsTheContiguousRunFromATimestep) {
  ActionQueue q(2, AggregateFn::kLatestOnly);
  q.Merge(0, std::vector<float>{0, 0, 1, 1, 2, 2});
  q.Merge(4, std::vector<float>{4, 4});                        // timestep 3 has no action
  EXPECT_EQ(q.Head(1, 10), (std::vector<float>{1, 1, 2, 2}));  // stops at the gap
  EXPECT_EQ(q.Head(0, 2), (std::vector<float>{0, 0, 1, 1}));   // at most max_rows
  EXPECT_TRUE(q.Head(3, 5).empty());
  EXPECT_TRUE(q.Head(0, 0).empty());
}

}  // namespace
}  // namespace sparseplan::client
