// The async robot loop on a fake clock against a scripted transport: when observations go out (threshold
// g, must-go, frameskip alignment) and what they carry (timestep, executed actions, latency budget, queued
// actions).
#include <gtest/gtest.h>

#include "client/async_robot.h"
#include "tests/client/async_robot_fixture.h"
#include "tests/client/fakes.h"

namespace sparseplan::client {
namespace {

using testing::AsyncRobotTest;

TEST_F(AsyncRobotTest, FirstObservationIsMustGoAtTimestepZeroAndActingWaitsForTheFirstChunk) {
  transport.reply_latency = absl::Milliseconds(180);  // the first chunk lands during the 4th period
  auto report = Run(5);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_FALSE(transport.sent.empty());
  const v1::StreamObservation& first = transport.sent[0].observation;
  EXPECT_EQ(first.observation().timestep(), 0);
  EXPECT_EQ(first.executed_actions().values_size(), 0);
  EXPECT_FALSE(first.observation().image().encoded().empty());  // PNG by default
  EXPECT_EQ(report->underruns, 0);  // nothing is held before the first chunk: the robot waits
  EXPECT_GE(report->must_go_sent, 1);
  EXPECT_EQ(transport.opens.size(), 1u);
  EXPECT_EQ(transport.opens[0].session_id(), "robot-1");
  ExpectConsecutive(5);
}

struct ThresholdCase {
  double g;
  std::vector<int64_t> sent;
  int64_t underruns;
};

class ThresholdTest : public AsyncRobotTest, public ::testing::WithParamInterface<ThresholdCase> {};

// Chunks of 10 that arrive within one period: the observation goes out at the first timestep whose
// queue holds <= g * 10 actions.
TEST_P(ThresholdTest, SendsWhenQueueOverChunkSizeIsAtMostG) {
  options.chunk_size_threshold = GetParam().g;
  auto report = Run(30);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(SentTimesteps(), GetParam().sent);
  EXPECT_EQ(report->underruns, GetParam().underruns);
  ExpectConsecutive(30);
}

std::vector<int64_t> Range(int64_t from, int64_t to, int64_t step) {
  std::vector<int64_t> v;
  for (int64_t t = from; t < to; t += step) v.push_back(t);
  return v;
}

INSTANTIATE_TEST_SUITE_P(
    Thresholds, ThresholdTest,
    ::testing::Values(ThresholdCase{0.5, {0, 5, 10, 15, 20, 25}, 0}, ThresholdCase{0.2, {0, 8, 16, 24}, 0},
                      ThresholdCase{1.0,
                                    [] {
                                      auto v = Range(1, 30, 1);
                                      v.insert(v.begin(), 0);
                                      return v;
                                    }(),
                                    0},
                      // g = 0: only an empty queue sends (must-go), and the robot holds while it waits.
                      ThresholdCase{0.0, {0, 10, 20}, 2}));

// Chunks of 10 at g = 0.5: each observation after the first goes out with 5 queued actions, which last
// 5 x 50 ms; the budget asks for the answer within 0.7 of that. The first (no chunk yet, nothing queued
// to protect) asks for its answer within 0.7 of the reply timeout, after which the robot would give up.
TEST_F(AsyncRobotTest, ObservationsAskForTheirPlanWithinTheTimeTheQueueLasts) {
  options.reply_timeout = absl::Seconds(4);
  auto report = Run(30);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_GE(transport.sent.size(), 3u);
  ASSERT_TRUE(transport.sent[0].observation.has_latency_budget_ms());
  EXPECT_DOUBLE_EQ(transport.sent[0].observation.latency_budget_ms(), 4000 * 0.7);
  for (size_t i = 1; i < transport.sent.size(); ++i) {
    const v1::StreamObservation& o = transport.sent[i].observation;
    ASSERT_TRUE(o.has_latency_budget_ms()) << i;
    EXPECT_DOUBLE_EQ(o.latency_budget_ms(), 5 * 50.0 * 0.7) << i;
  }
  // Off: no budget, the session's settings decide.
  options.latency_budget_fraction = 0;
  transport.sent.clear();
  auto off = Run(10);
  ASSERT_TRUE(off.ok()) << off.status();
  ASSERT_FALSE(transport.sent.empty());
  for (const auto& s : transport.sent) EXPECT_FALSE(s.observation.has_latency_budget_ms());
}

// Real-time chunking: each observation after the first carries the head of the queue the robot executes
// within its latency budget (ceil(175 ms / 50 ms) = 4 rows): rows of the chunk answering the previous
// observation (the fake's row i of the chunk for c is (100 + c, i)).
TEST_F(AsyncRobotTest, ObservationsCarryTheQueuedActionsWithinTheirLatencyBudget) {
  auto report = Run(30);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_GE(transport.sent.size(), 3u);
  EXPECT_FALSE(transport.sent[0].observation.has_queued_actions()) << "nothing queued before the first chunk";
  for (size_t i = 1; i < transport.sent.size(); ++i) {
    const v1::StreamObservation& o = transport.sent[i].observation;
    const int64_t t = o.observation().timestep(),
                  previous = transport.sent[i - 1].observation.observation().timestep();
    ASSERT_EQ(o.queued_actions().shape_size(), 2) << i;
    ASSERT_EQ(o.queued_actions().shape(0), 4) << i;
    ASSERT_EQ(o.queued_actions().shape(1), 2) << i;
    for (int r = 0; r < 4; ++r) {
      EXPECT_EQ(o.queued_actions().values(2 * r), 100.0f + previous) << i << " row " << r;
      EXPECT_EQ(o.queued_actions().values(2 * r + 1), static_cast<float>(t + r - previous))
          << i << " row " << r;
    }
  }
  EXPECT_EQ(report->queued_actions_sent, 4 * static_cast<int64_t>(transport.sent.size() - 1));
  // Without a budget: the whole queue (5 actions at g = 0.5, under chunk size - 1 = 9).
  options.latency_budget_fraction = 0;
  transport.sent.clear();
  ASSERT_TRUE(Run(30).ok());
  ASSERT_GE(transport.sent.size(), 3u);
  for (size_t i = 1; i < transport.sent.size(); ++i) {
    EXPECT_EQ(transport.sent[i].observation.queued_actions().shape(0), 5) << i;
  }
  // Off: none.
  options.queued_actions = false;
  transport.sent.clear();
  auto off = Run(30);
  ASSERT_TRUE(off.ok()) << off.status();
  for (const auto& s : transport.sent) EXPECT_FALSE(s.observation.has_queued_actions());
  EXPECT_EQ(off->queued_actions_sent, 0);
}

TEST_F(AsyncRobotTest, ObservationsAreNumberedByExecutedActionsAndCarryTheActionsSinceThePreviousOne) {
  transport.reply_latency = absl::Milliseconds(120);
  auto report = Run(40);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_GE(transport.sent.size(), 4u);
  int64_t previous = -1;
  for (const auto& s : transport.sent) {
    const v1::StreamObservation& o = s.observation;
    const int64_t t = o.observation().timestep();
    // The fake robot's proprio[0] counts the actions it executed before the frame.
    EXPECT_EQ(o.observation().proprio(0), static_cast<float>(t));
    if (previous < 0) {
      EXPECT_EQ(o.executed_actions().values_size(), 0);
    } else {
      ASSERT_EQ(o.executed_actions().shape_size(), 2);
      ASSERT_EQ(o.executed_actions().shape(0), t - previous);
      EXPECT_EQ(o.executed_actions().shape(1), 2);
      for (int64_t s2 = previous; s2 < t; ++s2) {
        for (int a = 0; a < 2; ++a) {
          EXPECT_EQ(o.executed_actions().values((s2 - previous) * 2 + a), robot.applied[s2][a])
              << "timestep " << s2;
        }
      }
    }
    previous = t;
  }
  ExpectConsecutive(40);
}

TEST_F(AsyncRobotTest, MustGoOverridesFrameskipAlignment) {
  options.align_to_frameskip = true;  // frameskip 5 from the fake session
  transport.chunk_rows = 3;
  auto report = Run(12);
  ASSERT_TRUE(report.ok()) << report.status();
  // At 2 the queue is below g but 2 is not 5 steps after 0, so the robot waits; at 3 the queue is empty
  // and the observation is must-go.
  EXPECT_EQ(SentTimesteps(), (std::vector<int64_t>{0, 3, 6, 9}));
  EXPECT_EQ(report->must_go_sent, 4);
}

TEST_F(AsyncRobotTest, AlignedObservationsAreFrameskipApart) {
  options.align_to_frameskip = true;
  options.chunk_size_threshold = 0.7;  // below g from 3 queued actions on (t = 3), aligned at 5
  auto report = Run(30);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(SentTimesteps(), (std::vector<int64_t>{0, 5, 10, 15, 20, 25}));
  EXPECT_EQ(report->underruns, 0);
}

}  // namespace
}  // namespace sparseplan::client
