// The async robot loop with a proposal source: candidates travel with each observation, clipped to the
// action bounds, and a failing proposer falls back to the server's own planning.
#include <gtest/gtest.h>

#include "client/async_robot.h"
#include "tests/client/async_robot_fixture.h"
#include "tests/client/fakes.h"

namespace sparseplan::client {
namespace {

using testing::AsyncRobotTest;
using testing::FakeProposals;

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

}  // namespace
}  // namespace sparseplan::client
