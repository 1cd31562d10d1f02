// Overload, expired deadlines and cancellation against the real server: a full queue refuses new work
// with RESOURCE_EXHAUSTED and a retry hint while admitted requests complete; a request whose deadline
// passes in the queue is dropped before the engine; a cancelled call leaves the server healthy.
#include <gtest/gtest.h>

#include <atomic>
#include <map>
#include <thread>

#include "absl/strings/numbers.h"
#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

// Polls the server log until `count` lines contain all of `needles` (bounded).
size_t WaitForLogLines(const ServerProcess& server, const std::vector<std::string>& needles, size_t count,
                       milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  size_t n = 0;
  while ((n = server.LogLines(needles).size()) < count && Clock::now() < until) {
    std::this_thread::sleep_for(milliseconds(25));
  }
  return n;
}

// A CEM request heavy enough to hold the engine for a while on this model (K samples x H steps).
v1::PlanRequest HeavyPlan(int samples, int iterations, int horizon) {
  v1::PlanRequest r = MakePlanRequest(samples, iterations, horizon);
  r.mutable_settings()->set_drop_ratio(0.0f);
  return r;
}

TEST(OverloadTest, FullQueueRefusesWithRetryHintAndAdmittedRequestsComplete) {
  // Two queued jobs at most, and a long batching window so queued jobs pile up.
  auto server = ServerProcess::Start(
      {.args = {"--threads", "2", "--quiet", "--max-queued-jobs", "2", "--max-queue-delay-us", "100000"}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto channel = Connect((*server)->address());
  auto stub = v1::Planner::NewStub(channel);

  constexpr int kCalls = 16;
  std::vector<grpc::StatusCode> codes(kCalls);
  std::vector<std::string> pushback(kCalls), messages(kCalls);
  std::vector<std::thread> threads;
  const v1::PlanRequest request = MakePlanRequest(/*samples=*/16, /*iterations=*/3, /*horizon=*/2);
  for (int i = 0; i < kCalls; ++i) {
    threads.emplace_back([&, i] {
      grpc::ClientContext context;
      SetTimeout(context, 60000);
      v1::PlanResponse response;
      const grpc::Status st = stub->Plan(&context, request, &response);
      codes[i] = st.error_code();
      messages[i] = st.error_message();
      pushback[i] = Trailer(context, "grpc-retry-pushback-ms");
      if (st.ok()) {
        EXPECT_EQ(response.iteration_best_costs_size(), 3);
      }
    });
  }
  for (std::thread& t : threads) t.join();

  int ok = 0, exhausted = 0;
  for (int i = 0; i < kCalls; ++i) {
    if (codes[i] == grpc::StatusCode::OK) {
      ++ok;
    } else if (codes[i] == grpc::StatusCode::RESOURCE_EXHAUSTED) {
      ++exhausted;
      EXPECT_NE(messages[i].find("queue is full"), std::string::npos) << messages[i];
      int64_t ms = -1;
      EXPECT_TRUE(absl::SimpleAtoi(pushback[i], &ms)) << "grpc-retry-pushback-ms: '" << pushback[i] << "'";
      EXPECT_GE(ms, 0);
      EXPECT_LE(ms, 10000);
    } else {
      ADD_FAILURE() << "call " << i << ": code " << codes[i] << ": " << messages[i];
    }
  }
  EXPECT_GT(exhausted, 0) << "the queue bound of 2 never refused any of " << kCalls << " concurrent calls";
  EXPECT_GT(ok, 0);

  // Refusal is not failure: the server still serves.
  EXPECT_EQ(HealthCheck(channel), "SERVING");
  grpc::ClientContext context;
  SetTimeout(context, 30000);
  v1::PlanResponse response;
  EXPECT_TRUE(stub->Plan(&context, request, &response).ok());
  // Idle connections make the server's drain wait for gRPC's GOAWAY handshake; close them first.
  stub.reset();
  channel.reset();
  EXPECT_EQ((*server)->Stop(), 0);
}

TEST(OverloadTest, ExpiredDeadlineNeverReachesTheEngine) {
  auto server = ServerProcess::Start({.args = {"--threads", "2", "--max-queue-delay-us", "0"}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto channel = Connect((*server)->address());
  auto stub = v1::Planner::NewStub(channel);

  // The blocker: two engine calls of ~1 s (several seconds on a loaded machine), so short-deadline work
  // arriving during the first one waits behind it.
  const v1::PlanRequest blocker = HeavyPlan(/*samples=*/128, /*iterations=*/2, /*horizon=*/4);
  v1::PlanResponse blocker_response;
  grpc::Status blocker_status;
  std::thread blocker_thread([&] {
    grpc::ClientContext context;
    SetTimeout(context, 90000);
    blocker_status = stub->Plan(&context, blocker, &blocker_response);
  });
  // Wait until the blocker's first iteration is in the engine (decoding and encoding take ~10 ms).
  std::this_thread::sleep_for(milliseconds(100));

  constexpr int kShort = 4;
  std::vector<std::thread> shorts;
  std::atomic<int> deadline_exceeded{0};
  for (int i = 0; i < kShort; ++i) {
    shorts.emplace_back([&] {
      grpc::ClientContext context;
      SetTimeout(context, 80);  // expires long before the blocker's engine call ends
      v1::PlanResponse response;
      const grpc::Status st = stub->Plan(&context, HeavyPlan(128, 1, 4), &response);
      if (st.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) ++deadline_exceeded;
    });
  }
  for (std::thread& t : shorts) t.join();
  blocker_thread.join();
  EXPECT_EQ(deadline_exceeded.load(), kShort);
  ASSERT_TRUE(blocker_status.ok()) << blocker_status.error_message();

  // The server itself concluded DEADLINE_EXCEEDED for each (it did not run them and answer late)...
  EXPECT_EQ(WaitForLogLines(**server, {"\"method\":\"Plan\"", "\"code\":\"DEADLINE_EXCEEDED\""}, kShort,
                            milliseconds(30000)),
            static_cast<size_t>(kShort))
      << (*server)->Log();
  // ... and none of them shared an engine call with the blocker, which ran after they had queued.
  EXPECT_EQ(blocker_response.imagination().batched_with(), 0);
  EXPECT_EQ(HealthCheck(channel), "SERVING");
  // Idle connections make the server's drain wait for gRPC's GOAWAY handshake; close them first.
  stub.reset();
  channel.reset();
  EXPECT_EQ((*server)->Stop(), 0);
}

TEST(OverloadTest, CancelledPlanLeavesTheServerHealthy) {
  // No per-request work limit: the second Plan must be admitted even when the first one's engine calls ran
  // slowly beside other tests and the cost model's correction grew (seen: RESOURCE_EXHAUSTED). The limit
  // has its own tests (bounded_work_test.cc).
  auto server = ServerProcess::Start({.args = {"--threads", "2", "--max-request-seconds", "0"}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto channel = Connect((*server)->address());
  auto stub = v1::Planner::NewStub(channel);

  for (int round = 0; round < 2; ++round) {
    grpc::ClientContext context;
    SetTimeout(context, 60000);
    v1::PlanResponse response;
    grpc::Status st;
    const auto t0 = Clock::now();
    // 100 short iterations (over 10 s in all): the server can only stop between engine calls.
    v1::PlanRequest request = MakePlanRequest(/*samples=*/32, /*iterations=*/100, /*horizon=*/2);
    std::thread call([&] { st = stub->Plan(&context, request, &response); });
    std::this_thread::sleep_for(milliseconds(400));
    context.TryCancel();
    call.join();
    EXPECT_EQ(st.error_code(), grpc::StatusCode::CANCELLED);
    EXPECT_LT(Clock::now() - t0, std::chrono::seconds(20));
  }
  // The server noticed and stopped the work (its log says CANCELLED, not OK after the full search).
  EXPECT_EQ(
      WaitForLogLines(**server, {"\"method\":\"Plan\"", "\"code\":\"CANCELLED\""}, 2, milliseconds(30000)),
      2u)
      << (*server)->Log();
  EXPECT_EQ(HealthCheck(channel), "SERVING");
  grpc::ClientContext context;
  SetTimeout(context, 20000);
  v1::RankResponse response;
  const grpc::Status st = stub->Rank(&context, MakeRankRequest(), &response);
  EXPECT_TRUE(st.ok()) << st.error_message();
  // Idle connections make the server's drain wait for gRPC's GOAWAY handshake; close them first.
  stub.reset();
  channel.reset();
  EXPECT_EQ((*server)->Stop(), 0);
}

}  // namespace
}  // namespace sparseplan::testing
