// AsyncRobotTest: the fixture of the async robot loop's tests. Each Run plays one episode with a fresh
// AsyncRobot over the fixture's fake clock, scripted transport and fake robot (tests/client/fakes.h), and
// logs every executed action; tests set `options` and the transport's behaviour before it.
#ifndef SPARSEPLAN_TESTS_CLIENT_ASYNC_ROBOT_FIXTURE_H_
#define SPARSEPLAN_TESTS_CLIENT_ASYNC_ROBOT_FIXTURE_H_

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "client/async_robot.h"
#include "tests/client/fakes.h"

namespace sparseplan::client::testing {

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

}  // namespace sparseplan::client::testing

#endif  // SPARSEPLAN_TESTS_CLIENT_ASYNC_ROBOT_FIXTURE_H_
