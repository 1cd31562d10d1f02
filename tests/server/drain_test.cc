// SIGTERM drain of the real server: health turns NOT_SERVING, in-flight calls complete, open streams
// end with UNAVAILABLE, new calls are refused, and the process exits 0 within the grace period.
#include <gtest/gtest.h>

#include <atomic>
#include <csignal>
#include <mutex>
#include <thread>

#include "grpc/health/v1/health.grpc.pb.h"
#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;
using std::chrono::seconds;
using HealthResponse = grpc::health::v1::HealthCheckResponse;

// Follows grpc.health.v1.Health/Watch on its own thread, recording every status it is sent.
class HealthWatcher {
 public:
  explicit HealthWatcher(const std::shared_ptr<grpc::Channel>& channel)
      : stub_(grpc::health::v1::Health::NewStub(channel)) {
    SetTimeout(context_, 60000);
    thread_ = std::thread([this] {
      grpc::health::v1::HealthCheckRequest request;
      auto reader = stub_->Watch(&context_, request);
      HealthResponse response;
      while (reader->Read(&response)) {
        std::lock_guard<std::mutex> lock(mu_);
        seen_.push_back(response.status());
      }
      reader->Finish();
    });
  }
  ~HealthWatcher() {
    context_.TryCancel();
    thread_.join();
  }
  // Waits (bounded) until `status` has been seen.
  bool WaitFor(HealthResponse::ServingStatus status, milliseconds timeout) {
    const auto until = Clock::now() + timeout;
    while (Clock::now() < until) {
      {
        std::lock_guard<std::mutex> lock(mu_);
        for (auto s : seen_) {
          if (s == status) return true;
        }
      }
      std::this_thread::sleep_for(milliseconds(10));
    }
    return false;
  }
  void Cancel() { context_.TryCancel(); }

 private:
  std::unique_ptr<grpc::health::v1::Health::Stub> stub_;
  grpc::ClientContext context_;
  std::mutex mu_;
  std::vector<HealthResponse::ServingStatus> seen_;
  std::thread thread_;
};

v1::PlanRequest SlowPlan() {
  // ~0.5 s per iteration for the three together (a few seconds on a loaded machine).
  v1::PlanRequest r = MakePlanRequest(/*samples=*/32, /*iterations=*/3, /*horizon=*/4);
  r.mutable_settings()->set_drop_ratio(0.0f);
  return r;
}

TEST(DrainTest, SigtermFinishesInFlightWorkAndExitsCleanly) {
  constexpr int kGraceSeconds = 20;
  auto server =
      ServerProcess::Start({.args = {"--threads", "2", "--drain-grace-s", std::to_string(kGraceSeconds)}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto channel = Connect((*server)->address());
  auto stub = v1::Planner::NewStub(channel);
  HealthWatcher health(channel);
  ASSERT_TRUE(health.WaitFor(HealthResponse::SERVING, seconds(10)));

  // An open robot session.
  grpc::ClientContext stream_context;
  SetTimeout(stream_context, 60000);
  auto stream = stub->Stream(&stream_context);
  {
    v1::StreamRequest open;
    *open.mutable_open() = MakeOpenSession("draining-robot");
    ASSERT_TRUE(stream->Write(open));
    v1::StreamResponse response;
    ASSERT_TRUE(stream->Read(&response));
    ASSERT_TRUE(stream->Write(MakeStreamObservation(0, 0, 0)));
    ASSERT_TRUE(stream->Read(&response));
  }

  // Slow plans in flight.
  constexpr int kPlans = 3;
  std::vector<grpc::Status> results(kPlans);
  std::vector<v1::PlanResponse> responses(kPlans);
  std::vector<std::thread> plans;
  std::atomic<int> started{0};
  for (int i = 0; i < kPlans; ++i) {
    plans.emplace_back([&, i] {
      grpc::ClientContext context;
      SetTimeout(context, 60000);
      ++started;
      results[i] = stub->Plan(&context, SlowPlan(), &responses[i]);
    });
  }
  while (started < kPlans) std::this_thread::sleep_for(milliseconds(5));
  std::this_thread::sleep_for(milliseconds(300));  // the calls have reached the server

  const auto sigterm = Clock::now();
  (*server)->Signal(SIGTERM);
  EXPECT_TRUE(health.WaitFor(HealthResponse::NOT_SERVING, seconds(10)));
  health.Cancel();

  // A new call is refused rather than started.
  {
    grpc::ClientContext context;
    SetTimeout(context, 10000);
    v1::RankResponse response;
    const grpc::Status st = stub->Rank(&context, MakeRankRequest(), &response);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE) << st.error_message();
  }

  // The stream: at most one more answer, then UNAVAILABLE so the robot reconnects elsewhere.
  if (stream->Write(MakeStreamObservation(5, 5, 5))) {
    v1::StreamResponse response;
    while (stream->Read(&response)) {
      EXPECT_TRUE(response.has_chunk());
    }
  }
  const grpc::Status stream_status = stream->Finish();
  EXPECT_EQ(stream_status.error_code(), grpc::StatusCode::UNAVAILABLE) << stream_status.error_message();

  for (std::thread& t : plans) t.join();
  for (int i = 0; i < kPlans; ++i) {
    EXPECT_TRUE(results[i].ok()) << "plan " << i << ": " << results[i].error_code() << " "
                                 << results[i].error_message();
    EXPECT_EQ(responses[i].iteration_best_costs_size(), 3);
  }

  const std::optional<int> code = (*server)->WaitExit(seconds(kGraceSeconds + 5));
  ASSERT_TRUE(code.has_value()) << "still running " << kGraceSeconds + 5 << " s after SIGTERM";
  EXPECT_EQ(*code, 0) << (*server)->Log();
  // Nothing was left to wait for, so the drain did not need the whole grace period.
  EXPECT_LT(Clock::now() - sigterm, seconds(kGraceSeconds));
  EXPECT_NE((*server)->Log().find("stopped"), std::string::npos);
}

TEST(DrainTest, IdleStreamDoesNotHoldTheServerPastTheGracePeriod) {
  constexpr int kGraceSeconds = 2;
  auto server =
      ServerProcess::Start({.args = {"--threads", "2", "--drain-grace-s", std::to_string(kGraceSeconds)}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto stub = v1::Planner::NewStub(Connect((*server)->address()));
  grpc::ClientContext context;
  SetTimeout(context, 60000);
  auto stream = stub->Stream(&context);
  v1::StreamRequest open;
  *open.mutable_open() = MakeOpenSession("idle-robot");
  ASSERT_TRUE(stream->Write(open));
  v1::StreamResponse response;
  ASSERT_TRUE(stream->Read(&response));

  const auto sigterm = Clock::now();
  (*server)->Signal(SIGTERM);
  // The robot sends nothing; the server ends the stream by the end of the grace period.
  EXPECT_FALSE(stream->Read(&response));
  const grpc::Status st = stream->Finish();
  EXPECT_FALSE(st.ok());
  const std::optional<int> code = (*server)->WaitExit(seconds(kGraceSeconds + 8));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << (*server)->Log();
  EXPECT_LT(Clock::now() - sigterm, seconds(kGraceSeconds + 5));
}

}  // namespace
}  // namespace sparseplan::testing
