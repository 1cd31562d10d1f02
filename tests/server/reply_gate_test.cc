// ReplyGate: open passes at once; closed holds a reply until Open, or until the reply's own limit.
#include "server/reply_gate.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

namespace sparseplan::server {
namespace {

TEST(ReplyGateTest, AnOpenGatePassesAtOnce) {
  ReplyGate gate;
  const absl::Time t0 = absl::Now();
  gate.Pass(absl::Seconds(5));
  EXPECT_LT(absl::Now() - t0, absl::Seconds(1));
}

TEST(ReplyGateTest, AClosedGateHoldsRepliesUntilItOpens) {
  ReplyGate gate;
  gate.Close();
  std::atomic<int> passed{0};
  std::thread reply([&] {
    gate.Pass(absl::Seconds(30));
    passed = 1;
  });
  absl::SleepFor(absl::Milliseconds(100));
  EXPECT_EQ(passed.load(), 0) << "a reply left through a closed gate";
  gate.Open();
  reply.join();
  EXPECT_EQ(passed.load(), 1);
  gate.Pass(absl::Seconds(5));  // open again: no wait
}

TEST(ReplyGateTest, AHeldReplyLeavesAfterItsLimit) {
  ReplyGate gate;
  gate.Close();
  const absl::Time t0 = absl::Now();
  gate.Pass(absl::Milliseconds(50));
  const absl::Duration waited = absl::Now() - t0;
  EXPECT_GE(waited, absl::Milliseconds(45));
  EXPECT_LT(waited, absl::Seconds(10));
}

}  // namespace
}  // namespace sparseplan::server
