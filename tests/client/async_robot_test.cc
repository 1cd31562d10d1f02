// The async robot loop on a fake clock against a scripted transport: when observations go out
// (threshold g, must-go, alignment) and what they carry (executed and queued actions), how chunks are
// numbered, merged and made stale, underruns, latency on the robot's clock, proposals, and resumption
// after broken streams.
#include "client/async_robot.h"

#include <gtest/gtest.h>

#include "client/percentile.h"
#include "tests/client/fakes.h"

namespace sparseplan::client {
namespace {

using testing::FakeClock;
using testing::FakeProposals;
using testing::FakeRobot;
using testing::FakeTransport;

class AsyncRobotTest : public ::testing::Test {
 protected:
  AsyncRobotTest() {
    options.action_dim = 2;
    options.control_period = absl::Milliseconds(50);
    options.reply_timeout = absl::Seconds(1);
    options.reconnect_timeout = absl::Seconds(5);
    options.aggregate = AggregateFn::kLatestOnly;
  }

  absl::StatusOr<EpisodeReport> Run(int64_t steps, ProposalSource* proposals = nullptr) {
    AsyncRobot loop(options, clock, transport, robot, proposals);
    EpisodeSpec spec;
    spec.open.set_session_id("robot-1");
    spec.open.mutable_goal()->add_proprio(1.0f);
    spec.max_steps = steps;
    spec.on_execute = [this](const ExecutedAction& e) { log.push_back(e); };
    return loop.RunEpisode(spec);
  }

  std::vector<int64_t> SentTimesteps() const {
    std::vector<int64_t> out;
    for (const auto& s : transport.sent) out.push_back(s.observation.observation().timestep());
    return out;
  }

  // Every timestep 0..n-1 executed exactly once, in order.
  void ExpectConsecutive(int64_t n) const {
    ASSERT_EQ(static_cast<int64_t>(log.size()), n);
    for (int64_t i = 0; i < n; ++i) ASSERT_EQ(log[i].timestep, i);
  }

  FakeClock clock;
  FakeTransport transport{clock};
  FakeRobot robot;
  AsyncRobotOptions options;
  std::vector<ExecutedAction> log;
};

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
    const int64_t t = o.observation().timestep(), previous = transport.sent[i - 1].observation.observation().timestep();
    ASSERT_EQ(o.queued_actions().shape_size(), 2) << i;
    ASSERT_EQ(o.queued_actions().shape(0), 4) << i;
    ASSERT_EQ(o.queued_actions().shape(1), 2) << i;
    for (int r = 0; r < 4; ++r) {
      EXPECT_EQ(o.queued_actions().values(2 * r), 100.0f + previous) << i << " row " << r;
      EXPECT_EQ(o.queued_actions().values(2 * r + 1), static_cast<float>(t + r - previous)) << i << " row " << r;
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

TEST_F(AsyncRobotTest, BrokenStreamResumesWithGoalAndHistoryAndNoActionRunsTwice) {
  // Observations at 0, 5, 10 (ticks 0, 6, 11); the stream breaks after tick 13.
  const absl::Duration t0 = clock.Now();
  transport.BreakAt(t0 + absl::Milliseconds(13 * 50 + 10), absl::UnavailableError("Socket closed"));
  auto report = Run(40);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->reconnects, 1);
  ASSERT_EQ(transport.opens.size(), 2u);
  const v1::OpenSession& reopen = transport.opens[1];
  EXPECT_EQ(reopen.session_id(), "robot-1");
  EXPECT_EQ(reopen.goal().proprio_size(), 1);  // the goal is resent
  const v1::History& h = reopen.history();
  ASSERT_EQ(h.observations_size(), 3);
  const int64_t end = h.observations(2).timestep();
  EXPECT_GE(end, 14);
  EXPECT_EQ(h.observations(1).timestep(), end - 5);
  EXPECT_EQ(h.observations(0).timestep(), end - 10);
  for (int i = 0; i < 3; ++i)
    EXPECT_EQ(h.observations(i).proprio(0), static_cast<float>(h.observations(i).timestep()));
  ASSERT_EQ(h.executed_actions().shape(0), 10);
  for (int64_t s = end - 10; s < end; ++s) {
    EXPECT_EQ(h.executed_actions().values((s - end + 10) * 2), robot.applied[s][0]);
  }
  // The first observation on the new stream continues after the resent history.
  const v1::StreamObservation* next = nullptr;
  for (const auto& s : transport.sent) {
    if (s.observation.observation().timestep() > end) {
      next = &s.observation;
      break;
    }
  }
  ASSERT_NE(next, nullptr);
  const int64_t t = next->observation().timestep();
  ASSERT_EQ(next->executed_actions().shape(0), t - end);
  for (int64_t s = end; s < t; ++s)
    EXPECT_EQ(next->executed_actions().values((s - end) * 2), robot.applied[s][0]);
  // The queue (up to 19) carried the robot through the outage.
  EXPECT_EQ(report->underruns, 0);
  ExpectConsecutive(40);
}

TEST_F(AsyncRobotTest, OutageLongerThanTheQueueHoldsThenResumes) {
  const absl::Duration t0 = clock.Now();
  transport.BreakAt(t0 + absl::Milliseconds(13 * 50 + 10), absl::UnavailableError("Socket closed"));
  transport.refuse_opens_from = t0 + absl::Milliseconds(500);  // the server restarts
  transport.refuse_opens_until = t0 + absl::Seconds(2);
  auto report = Run(80);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(transport.opens.size(), static_cast<size_t>(1 + report->reconnect_attempts));
  EXPECT_EQ(transport.opens.back().history().observations_size(), 3);
  EXPECT_EQ(report->reconnects, 1);
  EXPECT_GE(report->reconnect_attempts, 3);  // backoff: 0.1 s, 0.2 s, 0.4 s, 0.8 s, ...
  EXPECT_LE(report->reconnect_attempts, 8);  // not one per tick
  EXPECT_GT(report->underruns, 0);
  EXPECT_NE(report->last_error.find("connection refused"), std::string::npos);
  ExpectConsecutive(80);
}

TEST_F(AsyncRobotTest, PermanentErrorEndsTheEpisodeAtOnce) {
  transport.open_error = absl::UnauthenticatedError("Planner.Stream: unknown API key");
  const absl::Duration t0 = clock.Now();
  auto report = Run(100);
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_NE(report.status().message().find("API key"), std::string::npos);
  EXPECT_LT(clock.Now() - t0, absl::Milliseconds(200));
  EXPECT_EQ(transport.opens.size(), 1u);  // no retry
}

TEST_F(AsyncRobotTest, GivesUpAfterReconnectTimeout) {
  transport.refuse_opens_until = absl::InfiniteDuration();
  const absl::Duration t0 = clock.Now();
  auto report = Run(1000);
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_NE(report.status().message().find("connection refused"), std::string::npos);
  EXPECT_NEAR(absl::ToDoubleSeconds(clock.Now() - t0), 5.0, 0.2);
  EXPECT_LE(transport.opens.size(), 10u);
}

TEST_F(AsyncRobotTest, OverdueAnswerBreaksTheStreamAndTheRobotReconnects) {
  transport.unanswered = [](int64_t t) { return t == 5; };
  auto report = Run(60);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->reply_timeouts, 1);
  EXPECT_EQ(report->reconnects, 1);
  EXPECT_GT(report->underruns, 0);  // one second without answers outlasts the queue
  ExpectConsecutive(60);
}

TEST_F(AsyncRobotTest, ProposalsTravelWithEachObservation) {
  FakeProposals proposals;
  options.proposal_chunk_length = 10;
  options.action_low = {-1, -1};
  options.action_high = {0.25f, 1};
  auto report = Run(20, &proposals);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_FALSE(transport.sent.empty());
  for (const auto& s : transport.sent) {
    const v1::FloatArray& c = s.observation.candidates();
    ASSERT_EQ(c.shape_size(), 3);
    EXPECT_EQ(c.shape(0), 3);
    EXPECT_EQ(c.shape(1), 10);
    EXPECT_EQ(c.shape(2), 2);
    EXPECT_EQ(c.values(0), 0.25f);  // clipped to action_high
    EXPECT_EQ(c.values(1), 0.5f);
    EXPECT_FALSE(s.observation.has_queued_actions()) << "a ranked candidate is executed as given";
  }
  EXPECT_EQ(proposals.requests, static_cast<int>(transport.sent.size()));
  EXPECT_EQ(report->proposals_failed, 0);
  for (int index : report->candidate_indices) EXPECT_EQ(index, 0);
}

TEST_F(AsyncRobotTest, FailedProposalsFallBackToServerPlanning) {
  FakeProposals proposals;
  proposals.fail = true;
  options.proposal_chunk_length = 10;
  auto report = Run(20, &proposals);
  ASSERT_TRUE(report.ok()) << report.status();
  for (const auto& s : transport.sent) EXPECT_FALSE(s.observation.has_candidates());
  EXPECT_EQ(report->proposals_failed, report->observations_sent);
  EXPECT_NE(report->last_proposal_error.find("proposer down"), std::string::npos);
}

TEST_F(AsyncRobotTest, ModelWithAnotherActionSizeIsRejected) {
  transport.action_dim = 3;
  auto report = Run(10);
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(report.status().message().find("action_dim"), std::string::npos);
}

TEST_F(AsyncRobotTest, BadOptionsNameTheField) {
  options.chunk_size_threshold = 1.5;
  auto report = Run(10);
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(report.status().message().find("chunk_size_threshold"), std::string::npos);
  options.chunk_size_threshold = 0.5;
  options.safe_action = {0.0f};
  report = Run(10);
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.status().message().find("safe_action"), std::string::npos);
  options.safe_action = {};
  options.latency_budget_fraction = 1.5;
  report = Run(10);
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.status().message().find("latency_budget_fraction"), std::string::npos);
}

}  // namespace
}  // namespace sparseplan::client
