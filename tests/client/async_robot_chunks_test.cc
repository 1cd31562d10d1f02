// The async robot loop on a fake clock against a scripted transport: what it does with the chunks it
// receives: how they are numbered, merged and made stale, underruns, arrival (the stopping threshold), and
// latency on the robot's clock beside the server's timings.
#include <gtest/gtest.h>

#include "client/async_robot.h"
#include "core/ops/percentile.h"
#include "tests/client/async_robot_fixture.h"
#include "tests/client/fakes.h"

namespace sparseplan::client {
namespace {

using testing::AsyncRobotTest;
using testing::FakeTransport;

TEST_F(AsyncRobotTest, ChunkRowIIsExecutedAtObservationTimestepPlusI) {
  transport.reply_latency = absl::Milliseconds(120);
  auto report = Run(40);
  ASSERT_TRUE(report.ok()) << report.status();
  // latest_only: each executed action is row (t - c) of the chunk answering the observation at c.
  for (const ExecutedAction& e : log) {
    ASSERT_FALSE(e.held);
    ASSERT_GE(e.chunk_observation, 0);
    EXPECT_EQ(e.action[0], 100.0f + e.chunk_observation) << "timestep " << e.timestep;
    EXPECT_EQ(e.action[1], static_cast<float>(e.timestep - e.chunk_observation)) << "timestep " << e.timestep;
  }
}

TEST_F(AsyncRobotTest, StaleActionsAreDropped) {
  // Sent at t, answered 120 ms later: the robot is then at t + 3, so rows t..t+2 are stale.
  transport.reply_latency = absl::Milliseconds(120);
  auto report = Run(40);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_GE(report->chunks_received, 4);
  EXPECT_EQ(report->actions_stale, 3 * (report->chunks_received - 1));  // the first chunk finds t = 0
  for (const ExecutedAction& e : log) {
    if (e.chunk_observation > 0) {
      EXPECT_GE(e.timestep - e.chunk_observation, 3) << "timestep " << e.timestep;
    }
  }
  ExpectConsecutive(40);
}

struct AggregateCase {
  AggregateFn fn;
  float expected0;  // old 100 (chunk of observation 0), new 105 (observation 5)
  float expected1;  // old row 6, new row 1
};

class AggregateLoopTest : public AsyncRobotTest, public ::testing::WithParamInterface<AggregateCase> {};

TEST_P(AggregateLoopTest, OverlappingStepIsMerged) {
  options.aggregate = GetParam().fn;
  auto report = Run(12);
  ASSERT_TRUE(report.ok()) << report.status();
  // Observation 5's chunk (rows for 5..14) overlaps observation 0's (0..9) on 6..9; 5 was executed.
  ASSERT_EQ(SentTimesteps()[1], 5);
  EXPECT_EQ(log[6].chunk_observation, 5);
  EXPECT_NEAR(log[6].action[0], GetParam().expected0, 1e-4);
  EXPECT_NEAR(log[6].action[1], GetParam().expected1, 1e-4);
  EXPECT_EQ(log[5].action[0], 100.0f);   // executed before the new chunk arrived
  EXPECT_EQ(log[10].action[0], 105.0f);  // only the new chunk covers 10
}

INSTANTIATE_TEST_SUITE_P(Functions, AggregateLoopTest,
                         ::testing::Values(AggregateCase{AggregateFn::kWeightedAverage, 103.5f, 2.5f},
                                           AggregateCase{AggregateFn::kLatestOnly, 105.0f, 1.0f},
                                           AggregateCase{AggregateFn::kAverage, 102.5f, 3.5f},
                                           AggregateCase{AggregateFn::kConservative, 101.5f, 4.5f}));

TEST_F(AsyncRobotTest, EmptyQueueHoldsTheSafeActionAndCountsUnderruns) {
  options.chunk_size_threshold = 0.0;  // observe only when the queue is empty
  options.safe_action = {0.25f, -0.25f};
  transport.reply_latency = absl::Milliseconds(120);
  auto report = Run(30);
  ASSERT_TRUE(report.ok()) << report.status();
  // Empty at 10 and at 20; each answer takes three periods.
  std::vector<int64_t> held;
  for (const ExecutedAction& e : log) {
    if (!e.held) continue;
    held.push_back(e.timestep);
    EXPECT_EQ(e.action, (std::vector<float>{0.25f, -0.25f}));
    EXPECT_EQ(robot.applied[e.timestep], (std::vector<float>{0.25f, -0.25f}));
  }
  EXPECT_EQ(held, (std::vector<int64_t>{10, 11, 12, 20, 21, 22}));
  EXPECT_EQ(report->underruns, 6);
  EXPECT_EQ(SentTimesteps(), (std::vector<int64_t>{0, 10, 20}));
  EXPECT_EQ(report->must_go_sent, 3);
  ExpectConsecutive(30);
}

// Observed cost 1.0 until the observation at timestep 10, 0.1 from then on.
v1::ActionChunkReply WithObservedCost(const FakeTransport& t, const v1::StreamObservation& o) {
  v1::ActionChunkReply r = t.DefaultAnswer(o);
  r.set_observed_cost(o.observation().timestep() >= 10 ? 0.1f : 1.0f);
  return r;
}

TEST_F(AsyncRobotTest, ArrivedRobotStopsObservingAndHoldsStill) {
  transport.stop_cost = 0.3f;  // the server's threshold; options.stop_cost < 0 takes it
  transport.answer = [this](const v1::StreamObservation& o) { return WithObservedCost(transport, o); };
  auto report = Run(40);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_FLOAT_EQ(report->stop_cost, 0.3f);
  const std::vector<int64_t> sent = SentTimesteps();
  ASSERT_FALSE(sent.empty());
  EXPECT_EQ(sent.back(), 10) << "no observation after the one that showed arrival";
  ASSERT_GE(report->arrived_step, 10);
  EXPECT_LE(report->arrived_step, 12);  // its answer takes 20 ms: within a period
  ExpectConsecutive(40);
  for (const ExecutedAction& e : log) {
    if (e.timestep < report->arrived_step) {
      EXPECT_FALSE(e.arrived) << e.timestep;
    } else {
      EXPECT_TRUE(e.arrived && e.held) << e.timestep;
      EXPECT_EQ(robot.applied[e.timestep], (std::vector<float>{0.0f, 0.0f})) << e.timestep;
    }
  }
  EXPECT_EQ(report->underruns, 0) << "holding after arrival is not an underrun";
}

TEST_F(AsyncRobotTest, StopCostZeroNeverStopsAndAnExplicitOneOverridesTheServers) {
  transport.stop_cost = 0.3f;
  transport.answer = [this](const v1::StreamObservation& o) { return WithObservedCost(transport, o); };
  options.stop_cost = 0;
  auto off = Run(40);
  ASSERT_TRUE(off.ok()) << off.status();
  EXPECT_EQ(off->arrived_step, -1);
  EXPECT_GT(SentTimesteps().back(), 10);
  options.stop_cost = 0.05;  // stricter than the observed 0.1
  transport.sent.clear();
  log.clear();
  auto strict = Run(40);
  ASSERT_TRUE(strict.ok()) << strict.status();
  EXPECT_EQ(strict->arrived_step, -1);
  options.stop_cost = 0.5;
  log.clear();
  auto loose = Run(40);
  ASSERT_TRUE(loose.ok()) << loose.status();
  EXPECT_GE(loose->arrived_step, 10);
}

TEST_F(AsyncRobotTest, LatencyIsMeasuredOnTheRobotClockAndServerTimingsAreReported) {
  transport.reply_latency = absl::Milliseconds(120);
  auto report = Run(20);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(report->latency_ms.size(), static_cast<size_t>(report->chunks_received));
  for (double ms : report->latency_ms) EXPECT_NEAR(ms, 120.0, 1e-6);
  for (double ms : report->server_total_ms) EXPECT_EQ(ms, 7.5);
  for (double ms : report->overhead_ms) EXPECT_NEAR(ms, 120.0 - 7.5, 1e-6);
  for (double d : report->drop_ratios) EXPECT_EQ(d, 0.5);
  EXPECT_NEAR(Percentile(report->latency_ms, 50), 120.0, 1e-6);
  // capture_time_us is the robot's clock, informational only.
  EXPECT_EQ(transport.sent[0].observation.observation().capture_time_us(),
            absl::ToInt64Microseconds(transport.sent[0].at));
}

}  // namespace
}  // namespace sparseplan::client
