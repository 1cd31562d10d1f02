// Bounded work against the real server: a request whose caller has gone (deadline passed, call
// cancelled) stops within one chunk of engine work, however large it was, so the next request is served
// at once; and a request predicted over the per-request work limit is refused before any of it runs.
//
// The heavy request here is a CEM search of 4096 samples over 32 steps: one of its iterations alone is
// tens of seconds of engine time on 2 cores, run as ~2000 chunks of ~50 ms. Unchunked, the light request
// after it would wait for that iteration (its 10 s deadline would pass).
#include <gtest/gtest.h>

#include <chrono>
#include <thread>
#include <vector>

#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

using Clock = std::chrono::steady_clock;

v1::PlanRequest HeavyPlan() {
  v1::PlanRequest request = MakePlanRequest(4096, 100, 32);
  request.mutable_settings()->set_drop_ratio(0.0f);
  return request;
}

class BoundedWorkTest : public ::testing::Test {
 protected:
  void StartServer(std::vector<std::string> flags) {
    flags.insert(flags.end(), {"--threads", "2", "--quiet"});
    auto server = ServerProcess::Start({.args = flags, .calibrate = true});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    channel_ = Connect(server_->address());
    stub_ = v1::Planner::NewStub(channel_);
  }
  void TearDown() override {
    stub_.reset();
    channel_.reset();
    if (server_) EXPECT_EQ(server_->Stop(), 0);
  }
  // A small Rank: OK within 10 s, with the time it queued behind other work.
  void ExpectLightRankServedPromptly() {
    grpc::ClientContext context;
    SetTimeout(context, 10000);
    v1::RankResponse response;
    const grpc::Status st = stub_->Rank(&context, MakeRankRequest(4, 1), &response);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_LT(response.timings().queue_ms(), 5000) << "queued behind abandoned work";
  }

  std::unique_ptr<ServerProcess> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Planner::Stub> stub_;
};

TEST_F(BoundedWorkTest, ARequestThatCannotMeetItsDeadlineIsRefusedBeforeItRuns) {
  StartServer({"--max-request-seconds", "0"});
  grpc::ClientContext context;
  SetTimeout(context, 400);
  v1::PlanResponse response;
  const auto t0 = Clock::now();
  const grpc::Status st = stub_->Plan(&context, HeavyPlan(), &response);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << st.error_message();
  EXPECT_NE(st.error_message().find("nothing was run"), std::string::npos) << st.error_message();
  EXPECT_LT(Clock::now() - t0, std::chrono::seconds(2));
  ExpectLightRankServedPromptly();
}

TEST_F(BoundedWorkTest, OverloadIsRefusedWithARetryHintWhenTheQueueWouldMakeARequestLate) {
  StartServer({"--max-request-seconds", "0"});
  v1::PlanRequest medium = MakePlanRequest(256, 4, 5);
  medium.mutable_settings()->set_drop_ratio(0.5f);
  // Alone: how long it takes.
  v1::PlanResponse response;
  {
    grpc::ClientContext context;
    SetTimeout(context, 60000);
    ASSERT_TRUE(stub_->Plan(&context, medium, &response).ok());
  }
  const double alone_ms = response.timings().total_ms();
  // Four heavy clients (four connections: four peers) keep the engine busy. Under fair queueing the
  // medium request would get a fifth of the engine: about 5x its time alone, past a deadline of 2.5x.
  std::vector<std::unique_ptr<grpc::ClientContext>> contexts;
  std::vector<std::thread> heavy;
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  for (int i = 0; i < 4; ++i) {
    contexts.push_back(std::make_unique<grpc::ClientContext>());  // no deadline: predicted far beyond any
    channels.push_back(grpc::CreateCustomChannel(server_->address(), grpc::InsecureChannelCredentials(), [i] {
      grpc::ChannelArguments args;
      args.SetInt("sparseplan.test.channel", i);  // no sharing
      return args;
    }()));
    heavy.emplace_back([&, i, channel = channels.back()] {
      v1::PlanResponse r;
      v1::Planner::NewStub(channel)->Plan(contexts[i].get(), HeavyPlan(), &r);
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  grpc::ClientContext context;
  SetTimeout(context, static_cast<int64_t>(2.5 * alone_ms) + 20);
  const auto t0 = Clock::now();
  const grpc::Status st = stub_->Plan(&context, medium, &response);
  const double answered_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  for (auto& c : contexts) c->TryCancel();
  for (auto& t : heavy) t.join();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
      << st.error_message() << " (alone " << alone_ms << " ms)";
  EXPECT_NE(st.error_message().find("planner overloaded"), std::string::npos) << st.error_message();
  EXPECT_NE(Trailer(context, "grpc-retry-pushback-ms"), "");
  EXPECT_LT(answered_ms, alone_ms) << "refused only after waiting";
}

TEST_F(BoundedWorkTest, ACancelledRequestStopsWithinAChunk) {
  StartServer({"--max-request-seconds", "0"});
  grpc::ClientContext context;  // no deadline (any would be refused: the search is predicted at minutes)
  v1::PlanResponse response;
  std::thread canceller([&context] {
    std::this_thread::sleep_for(std::chrono::milliseconds(400));
    context.TryCancel();
  });
  const grpc::Status st = stub_->Plan(&context, HeavyPlan(), &response);
  canceller.join();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::CANCELLED) << st.error_message();
  // The server learns of the cancellation asynchronously; the abandoned search stops within a chunk.
  ExpectLightRankServedPromptly();
}

TEST_F(BoundedWorkTest, WorkOverTheLimitIsRefusedBeforeAnyRuns) {
  StartServer({"--max-request-seconds", "2"});
  grpc::ClientContext context;
  SetTimeout(context, 10000);
  v1::PlanResponse response;
  const auto t0 = Clock::now();
  const grpc::Status st = stub_->Plan(&context, HeavyPlan(), &response);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(st.error_message().find("4096 candidates x horizon 32 x 100 iterations, 64 of 64 tokens"),
            std::string::npos)
      << st.error_message();
  EXPECT_NE(st.error_message().find("per-request work limit of 2.0 s"), std::string::npos)
      << st.error_message();
  EXPECT_LT(Clock::now() - t0, std::chrono::seconds(2));
  // Within the limit: served.
  grpc::ClientContext ok_context;
  SetTimeout(ok_context, 20000);
  EXPECT_TRUE(stub_->Plan(&ok_context, MakePlanRequest(16, 2, 2), &response).ok());
}

}  // namespace
}  // namespace sparseplan::testing
