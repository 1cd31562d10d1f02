// PlannerClient and GrpcStreamTransport against an in-process fake Planner service (no server code):
// retries happen for UNAVAILABLE only and within the deadline, the API key travels on every call, errors
// keep their code and name the RPC, options are validated, and the stream transport reports opened,
// chunks and closing statuses as events.
#include "client/planner_client.h"

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "client/grpc_stream_transport.h"

namespace sparseplan::client {
namespace {

class FakePlanner final : public v1::Planner::Service {
 public:
  std::atomic<int> rank_calls{0}, plan_calls{0};
  std::atomic<int> rank_failures{0};  // the first N Rank calls fail with UNAVAILABLE
  grpc::StatusCode plan_code = grpc::StatusCode::INVALID_ARGUMENT;
  std::string last_key;
  std::atomic<bool> stream_saw_half_close{false};

  grpc::Status Rank(grpc::ServerContext* context, const v1::RankRequest*,
                    v1::RankResponse* response) override {
    auto it = context->client_metadata().find("x-api-key");
    last_key =
        it == context->client_metadata().end() ? "" : std::string(it->second.data(), it->second.size());
    if (rank_calls.fetch_add(1) < rank_failures)
      return grpc::Status(grpc::StatusCode::UNAVAILABLE, "warming up");
    response->add_ranked()->set_index(2);
    return grpc::Status::OK;
  }
  grpc::Status Plan(grpc::ServerContext*, const v1::PlanRequest*, v1::PlanResponse*) override {
    ++plan_calls;
    return grpc::Status(plan_code, "settings.cem.samples: must be > 0");
  }
  // Opens, answers each observation with a 3-row chunk; timestep 99 ends the call UNAUTHENTICATED.
  grpc::Status Stream(grpc::ServerContext*,
                      grpc::ServerReaderWriter<v1::StreamResponse, v1::StreamRequest>* stream) override {
    v1::StreamRequest request;
    if (!stream->Read(&request) || !request.has_open())
      return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "open");
    v1::StreamResponse response;
    response.mutable_opened()->set_session_id(request.open().session_id());
    response.mutable_opened()->set_action_dim(2);
    stream->Write(response);
    while (stream->Read(&request)) {
      const int64_t t = request.observation().observation().timestep();
      if (t == 99) return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "unknown API key");
      response.Clear();
      v1::ActionChunkReply* reply = response.mutable_chunk();
      reply->set_observation_timestep(t);
      reply->mutable_chunk()->set_start_timestep(t);
      reply->mutable_chunk()->mutable_actions()->add_shape(3);
      reply->mutable_chunk()->mutable_actions()->add_shape(2);
      for (int i = 0; i < 6; ++i) reply->mutable_chunk()->mutable_actions()->add_values(0.1f * i);
      stream->Write(response);
    }
    stream_saw_half_close = true;
    return grpc::Status::OK;
  }
};

class PlannerClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port_);
    builder.RegisterService(&service_);
    server_ = builder.BuildAndStart();
    ASSERT_NE(server_, nullptr);
    options_.target = "127.0.0.1:" + std::to_string(port_);
    options_.api_key = "k-123";
    options_.initial_backoff = absl::Milliseconds(5);
    options_.max_backoff = absl::Milliseconds(20);
  }
  void TearDown() override { server_->Shutdown(); }

  std::unique_ptr<PlannerClient> Client() {
    auto client = PlannerClient::Create(options_);
    EXPECT_TRUE(client.ok()) << client.status();
    return std::move(*client);
  }

  FakePlanner service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  PlannerClientOptions options_;
};

TEST_F(PlannerClientTest, UnavailableIsRetriedWithTheApiKey) {
  service_.rank_failures = 2;
  auto response = Client()->Rank(v1::RankRequest());
  ASSERT_TRUE(response.ok()) << response.status();
  EXPECT_EQ(response->ranked(0).index(), 2);
  EXPECT_EQ(service_.rank_calls, 3);
  EXPECT_EQ(service_.last_key, "k-123");
}

TEST_F(PlannerClientTest, RetriesStopAtMaxAttempts) {
  service_.rank_failures = 100;
  options_.max_attempts = 3;
  auto response = Client()->Rank(v1::RankRequest());
  ASSERT_FALSE(response.ok());
  EXPECT_EQ(response.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(service_.rank_calls, 3);
  EXPECT_NE(response.status().message().find("Planner.Rank: warming up"), std::string::npos);
}

TEST_F(PlannerClientTest, OtherCodesAreNotRetried) {
  for (grpc::StatusCode code : {grpc::StatusCode::INVALID_ARGUMENT, grpc::StatusCode::RESOURCE_EXHAUSTED,
                                grpc::StatusCode::DEADLINE_EXCEEDED, grpc::StatusCode::INTERNAL}) {
    service_.plan_calls = 0;
    service_.plan_code = code;
    auto response = Client()->Plan(v1::PlanRequest());
    ASSERT_FALSE(response.ok());
    EXPECT_EQ(static_cast<int>(response.status().code()), static_cast<int>(code));
    EXPECT_EQ(service_.plan_calls, 1) << "code " << code;
  }
  // The server's message (naming the field) survives, prefixed with the RPC.
  service_.plan_code = grpc::StatusCode::INVALID_ARGUMENT;
  auto response = Client()->Plan(v1::PlanRequest());
  EXPECT_EQ(response.status().message(), "Planner.Plan: settings.cem.samples: must be > 0");
}

TEST_F(PlannerClientTest, DeadlineBoundsAllAttempts) {
  server_->Shutdown();  // nothing listens any more: every attempt fails fast with UNAVAILABLE
  options_.max_attempts = 5;
  options_.initial_backoff = absl::Milliseconds(200);
  options_.max_backoff = absl::Seconds(1);
  auto client = Client();
  const auto start = std::chrono::steady_clock::now();
  auto response = client->Rank(v1::RankRequest(), absl::Milliseconds(300));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_FALSE(response.ok());
  EXPECT_LT(seconds, 2.0);
}

TEST(ServiceConfigTest, RetriesUnaryMethodsOnUnavailableOnly) {
  PlannerClientOptions o;
  const std::string json = ServiceConfigJson(o);
  EXPECT_NE(json.find(R"("retryableStatusCodes":["UNAVAILABLE"])"), std::string::npos);
  EXPECT_NE(json.find(R"("method":"Rank")"), std::string::npos);
  EXPECT_NE(json.find(R"("method":"Plan")"), std::string::npos);
  EXPECT_NE(json.find(R"("service":"sparseplan.v1.Models")"), std::string::npos);
  EXPECT_EQ(json.find("Stream"), std::string::npos);
  EXPECT_NE(json.find(R"("maxAttempts":5)"), std::string::npos);
  o.max_attempts = 1;
  EXPECT_EQ(ServiceConfigJson(o).find("retryPolicy"), std::string::npos);
}

TEST(ServiceConfigTest, BalancesRoundRobinUnlessPickFirstIsChosen) {
  PlannerClientOptions o;
  EXPECT_NE(ServiceConfigJson(o).find(R"("loadBalancingConfig":[{"round_robin":{}}])"), std::string::npos)
      << ServiceConfigJson(o);
  o.load_balancing = "pick_first";
  EXPECT_NE(ServiceConfigJson(o).find(R"("loadBalancingConfig":[{"pick_first":{}}])"), std::string::npos);
  o.max_attempts = 1;
  EXPECT_NE(ServiceConfigJson(o).find(R"("loadBalancingConfig":[{"pick_first":{}}])"), std::string::npos);
}

TEST(PlannerClientOptionsTest, BadOptionsNameTheField) {
  PlannerClientOptions o;
  o.max_attempts = 9;
  auto c = PlannerClient::Create(o);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(c.status().message().find("max_attempts"), std::string::npos);
  o = PlannerClientOptions();
  o.load_balancing = "random";
  c = PlannerClient::Create(o);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(c.status().message().find("load_balancing"), std::string::npos);
  o = PlannerClientOptions();
  o.tls_ca_file = "/nonexistent/ca.pem";
  c = PlannerClient::Create(o);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(c.status().message().find("tls_ca_file"), std::string::npos);
  o = PlannerClientOptions();
  o.tls_cert_file = "/tmp/cert.pem";
  c = PlannerClient::Create(o);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("tls_key_file"), std::string::npos);
}

// Polls `transport` (up to 5 s) for the next event.
std::optional<TransportEvent> NextEvent(ChunkTransport& transport) {
  for (int i = 0; i < 500; ++i) {
    if (auto e = transport.Poll()) return e;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return std::nullopt;
}

v1::StreamObservation ObservationAt(int64_t t) {
  v1::StreamObservation o;
  o.mutable_observation()->set_timestep(t);
  return o;
}

TEST_F(PlannerClientTest, StreamTransportReportsOpenedChunksAndTheClosingStatus) {
  auto client = Client();
  SteadyClock clock;
  GrpcStreamTransport transport(*client, clock);
  v1::OpenSession open;
  open.set_session_id("s-1");
  transport.Open(open);
  auto e = NextEvent(transport);
  ASSERT_TRUE(e.has_value());
  ASSERT_EQ(e->kind, TransportEvent::Kind::kOpened);
  EXPECT_EQ(e->opened.session_id(), "s-1");
  EXPECT_GT(e->received, absl::ZeroDuration());

  transport.Send(ObservationAt(4));
  e = NextEvent(transport);
  ASSERT_TRUE(e.has_value());
  ASSERT_EQ(e->kind, TransportEvent::Kind::kChunk);
  EXPECT_EQ(e->chunk.chunk().start_timestep(), 4);

  transport.Send(ObservationAt(99));
  e = NextEvent(transport);
  ASSERT_TRUE(e.has_value());
  ASSERT_EQ(e->kind, TransportEvent::Kind::kClosed);
  EXPECT_EQ(e->status.code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(e->status.message(), "Planner.Stream: unknown API key");
}

TEST_F(PlannerClientTest, StreamTransportCloseHalfClosesAndReopenForgetsTheOldStream) {
  auto client = Client();
  SteadyClock clock;
  GrpcStreamTransport transport(*client, clock);
  transport.Open(v1::OpenSession());
  ASSERT_EQ(NextEvent(transport)->kind, TransportEvent::Kind::kOpened);
  transport.Send(ObservationAt(1));
  // Re-opening abandons the first stream: its answer (if any) is never reported.
  v1::OpenSession again;
  again.set_session_id("second");
  transport.Open(again);
  auto e = NextEvent(transport);
  ASSERT_TRUE(e.has_value());
  ASSERT_EQ(e->kind, TransportEvent::Kind::kOpened);
  EXPECT_EQ(e->opened.session_id(), "second");
  transport.Close();
  EXPECT_FALSE(transport.Poll().has_value());
  for (int i = 0; i < 200 && !service_.stream_saw_half_close; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_TRUE(service_.stream_saw_half_close);
}

TEST(StreamTransportTest, UnreachableServerWaitsForReadyOrFailsFast) {
  PlannerClientOptions o;
  o.target = "127.0.0.1:1";  // nothing listens on port 1
  SteadyClock clock;
  {
    // Default: the open waits for the server (the robot bounds it); closing cancels it promptly.
    auto client = PlannerClient::Create(o);
    ASSERT_TRUE(client.ok());
    GrpcStreamTransport transport(**client, clock);
    transport.Open(v1::OpenSession());
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    EXPECT_FALSE(transport.Poll().has_value());
    const auto start = std::chrono::steady_clock::now();
    transport.Close();
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(3));
  }
  o.stream_wait_for_ready = false;
  auto client = PlannerClient::Create(o);
  ASSERT_TRUE(client.ok());
  GrpcStreamTransport transport(**client, clock);
  transport.Open(v1::OpenSession());
  auto e = NextEvent(transport);
  ASSERT_TRUE(e.has_value());
  EXPECT_EQ(e->kind, TransportEvent::Kind::kClosed);
  EXPECT_EQ(e->status.code(), absl::StatusCode::kUnavailable);
}

}  // namespace
}  // namespace sparseplan::client
