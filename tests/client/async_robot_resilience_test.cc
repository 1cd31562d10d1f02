// The async robot loop on a fake clock against a scripted transport: resumption after broken streams and
// overdue answers (goal and history resent, no action run twice, backoff), and the errors that end an
// episode at once or after the reconnect timeout.
#include <gtest/gtest.h>

#include "client/async_robot.h"
#include "tests/client/async_robot_fixture.h"
#include "tests/client/fakes.h"

namespace sparseplan::client {
namespace {

using testing::AsyncRobotTest;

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

TEST_F(AsyncRobotTest, ModelWithAnotherActionSizeIsRejected) {
  transport.action_dim = 3;
  auto report = Run(10);
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(report.status().message().find("action_dim"), std::string::npos);
}

}  // namespace
}  // namespace sparseplan::client
