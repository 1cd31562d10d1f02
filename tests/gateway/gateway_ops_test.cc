// Operations surface of the real sparseplan-server binary: Prometheus metrics, /healthz and /readyz,
// drain behaviour on SIGTERM, TLS on the gateway, and the new flags (command line and --config).
#include <grpcpp/grpcpp.h>
#include <signal.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "google/protobuf/util/json_util.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "sparseplan/v1/planner.grpc.pb.h"
#include "tests/gateway/api_requests.h"
#include "tests/gateway/http_client.h"
#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"
#include "tests/support/test_certificates.h"

namespace sparseplan::testing {
namespace {

using nlohmann::json;

// The value of the sample `series` (name with its labels, exactly as exposed), or -1 when absent.
double SampleValue(const std::string& text, const std::string& series) {
  size_t at = 0;
  while ((at = text.find(series + " ", at)) != std::string::npos) {
    if (at == 0 || text[at - 1] == '\n') {
      const size_t start = at + series.size() + 1;
      double value = -1;
      if (absl::SimpleAtod(text.substr(start, text.find('\n', start) - start), &value)) return value;
    }
    at += series.size();
  }
  return -1;
}

std::unique_ptr<v1::Planner::Stub> PlannerStub(const ServerProcess& server) {
  return v1::Planner::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(server.grpc_port()),
                                                  grpc::InsecureChannelCredentials()));
}

grpc::Status RankOverGrpc(const ServerProcess& server, const json& body) {
  v1::RankRequest request;
  v1::RankResponse response;
  EXPECT_TRUE(google::protobuf::util::JsonStringToMessage(body.dump(), &request).ok());
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  return PlannerStub(server)->Rank(&context, request, &response);
}

TEST(MetricsTest, EveryStreamObservationCountsLikeAUnaryCall) {
  // Robots reach the server through Planner.Stream: each answered observation is a call in the series
  // (queue, imagine, encode, drop ratio), the stream itself one more when it ends.
  auto server = ServerProcess::Start({.threads = 1});
  ASSERT_TRUE(server.ok()) << server.status();
  const ServerProcess& s = **server;
  constexpr int kObservations = 3;
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    auto stream = PlannerStub(s)->Stream(&context);
    v1::StreamRequest open;
    *open.mutable_open() = sparseplan::testing::MakeOpenSession("metrics", 16, 2, 2);
    v1::StreamResponse response;
    ASSERT_TRUE(stream->Write(open));
    ASSERT_TRUE(stream->Read(&response));
    for (int i = 0; i < kObservations; ++i) {
      const int64_t t = static_cast<int64_t>(i) * sparseplan::testing::kFrameskip;
      ASSERT_TRUE(stream->Write(
          sparseplan::testing::MakeStreamObservation(t, i == 0 ? 0 : sparseplan::testing::kFrameskip, i)));
      ASSERT_TRUE(stream->Read(&response));
      ASSERT_TRUE(response.has_chunk());
    }
    ASSERT_TRUE(stream->WritesDone());
    ASSERT_TRUE(stream->Finish().ok());
  }
  const HttpResponse scrape = Get(s.metrics_url("/metrics"));
  ASSERT_EQ(scrape.status, 200) << scrape.error;
  const std::string& text = scrape.body;
  EXPECT_EQ(
      SampleValue(text, R"(sparseplan_requests_total{code="OK",method="Stream.Observe",transport="grpc"})"),
      kObservations)
      << text;
  EXPECT_EQ(
      SampleValue(text, R"(sparseplan_request_seconds_count{method="Stream.Observe",transport="grpc"})"),
      kObservations);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_requests_total{code="OK",method="Stream",transport="grpc"})"), 1)
      << text;
  for (const char* histogram : {"sparseplan_queue_seconds", "sparseplan_imagine_seconds",
                                "sparseplan_drop_ratio", "sparseplan_encode_seconds"}) {
    EXPECT_EQ(SampleValue(text, std::string(histogram) + R"(_count{transport="grpc"})"), kObservations)
        << histogram << "\n"
        << text;
  }
  // Each observation's CEM iterations are engine calls, each observed (exactly) in the batch series.
  EXPECT_GE(SampleValue(text, "sparseplan_batch_jobs_count"), kObservations) << text;
  EXPECT_EQ(SampleValue(text, "sparseplan_batch_jobs_count"),
            SampleValue(text, "sparseplan_engine_calls_total"));
  // The log has one line for the stream, none per observation.
  EXPECT_EQ(s.Log().find(R"("method":"Stream.Observe")"), std::string::npos);
  EXPECT_NE(s.Log().find(R"("method":"Stream")"), std::string::npos) << s.Log();
}

TEST(MetricsTest, CountsRequestsAndObservesHistograms) {
  // Listener settings through --config, to cover the config keys of the new flags.
  auto server = ServerProcess::Start({.http = true, .threads = 1, .via_config = true});
  ASSERT_TRUE(server.ok()) << server.status();
  const ServerProcess& s = **server;
  constexpr int kHttpRanks = 3;
  for (int i = 0; i < kHttpRanks; ++i) {
    const HttpResponse r = Post(s.http_url("/v1/planner:rank"), RankJson().dump());
    ASSERT_EQ(r.status, 200) << r.body << r.error;
  }
  ASSERT_TRUE(RankOverGrpc(s, RankJson()).ok());
  EXPECT_EQ(Post(s.http_url("/v1/planner:rank"), RankJson(4, 2, "absent").dump()).status, 404);

  const HttpResponse scrape = Get(s.metrics_url("/metrics"));
  ASSERT_EQ(scrape.status, 200) << scrape.error;
  EXPECT_EQ(scrape.headers.at("content-type").rfind("text/plain; version=0.0.4", 0), 0u);
  const std::string& text = scrape.body;
  EXPECT_EQ(SampleValue(text, R"(sparseplan_requests_total{code="OK",method="Rank",transport="http"})"),
            kHttpRanks)
      << text;
  EXPECT_EQ(SampleValue(text, R"(sparseplan_requests_total{code="OK",method="Rank",transport="grpc"})"), 1);
  EXPECT_EQ(
      SampleValue(text, R"(sparseplan_requests_total{code="NOT_FOUND",method="Rank",transport="http"})"), 1)
      << text;
  EXPECT_EQ(SampleValue(text, R"(sparseplan_request_seconds_count{method="Rank",transport="http"})"),
            kHttpRanks + 1)
      << text;
  EXPECT_EQ(
      SampleValue(text, R"(sparseplan_request_seconds_bucket{method="Rank",transport="http",le="+Inf"})"),
      kHttpRanks + 1);
  for (const char* histogram :
       {"sparseplan_queue_seconds", "sparseplan_imagine_seconds", "sparseplan_drop_ratio"}) {
    EXPECT_EQ(SampleValue(text, std::string(histogram) + R"(_count{transport="http"})"), kHttpRanks)
        << histogram << "\n"
        << text;
    EXPECT_EQ(SampleValue(text, std::string(histogram) + R"(_count{transport="grpc"})"), 1) << histogram;
    EXPECT_NE(text.find(std::string(histogram) + R"(_bucket{transport="http",le=)"), std::string::npos)
        << histogram;
  }
  EXPECT_EQ(SampleValue(text, R"(sparseplan_drop_ratio_bucket{transport="http",le="0.55"})"), kHttpRanks)
      << text;
  // The build is named once.
  EXPECT_NE(text.find("sparseplan_build_info{"), std::string::npos) << text;
  // Each Rank is one job; batch sizes are observed per engine call and the scrape samples the batcher
  // counters first, so these are exact.
  const double calls = SampleValue(text, "sparseplan_engine_calls_total");
  EXPECT_GE(calls, 1) << text;
  EXPECT_EQ(SampleValue(text, "sparseplan_batch_jobs_count"), calls) << text;
  EXPECT_EQ(SampleValue(text, "sparseplan_batch_rows_count"), calls) << text;
  EXPECT_EQ(SampleValue(text, "sparseplan_batch_jobs_sum"), kHttpRanks + 1) << text;
  EXPECT_GT(SampleValue(text, "sparseplan_batch_rows_sum"), 0) << text;
  EXPECT_EQ(SampleValue(text, "sparseplan_tokens_total"), SampleValue(text, "sparseplan_batch_rows_sum"));
  for (const char* series :
       {"sparseplan_jobs_expired_total", "sparseplan_jobs_cancelled_total", "sparseplan_jobs_rejected_total",
        "sparseplan_active_sessions", "sparseplan_queue_depth"}) {
    EXPECT_EQ(SampleValue(text, series), 0) << series << "\n" << text;
  }
  // The HTTP calls are in the request log too, marked as such.
  EXPECT_NE(s.Log().find(R"("transport":"http")"), std::string::npos) << s.Log();
}

TEST(ProbeTest, ReadyzTurns503OnSigtermWhileStillServing) {
  auto server = ServerProcess::Start({.args = {"--drain-delay-s", "3"}, .http = true, .threads = 1});
  ASSERT_TRUE(server.ok()) << server.status();
  ServerProcess& s = **server;
  HttpResponse r = Get(s.metrics_url("/healthz"));
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.body, "ok\n");
  r = Get(s.metrics_url("/readyz"));
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.body, "ready\n");

  s.Signal(SIGTERM);
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  do {
    r = Get(s.metrics_url("/readyz"));
  } while (r.status == 200 && std::chrono::steady_clock::now() < give_up);
  EXPECT_EQ(r.status, 503) << r.body << r.error;
  EXPECT_NE(r.body.find("draining"), std::string::npos) << r.body;
  // Within the drain delay: live, and still answering calls (load balancers are catching up).
  EXPECT_EQ(Get(s.metrics_url("/healthz")).status, 200);
  EXPECT_EQ(Get(s.http_url("/v1/models")).status, 200);
  EXPECT_EQ(s.WaitExit(std::chrono::seconds(30)), 0) << s.Log();
  EXPECT_NE(s.Log().find(R"("msg":"stopped")"), std::string::npos) << s.Log();
}

TEST(DrainTest, NewHttpCallsGet503WhileDraining) {
  auto server = ServerProcess::Start({.args = {"--drain-grace-s", "3"}, .http = true, .threads = 1});
  ASSERT_TRUE(server.ok()) << server.status();
  ServerProcess& s = **server;
  // An open stream keeps the gRPC drain waiting for its grace period, so the drain is observable.
  auto stub = PlannerStub(s);
  grpc::ClientContext context;
  auto stream = stub->Stream(&context);
  v1::StreamRequest open;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(OpenSessionJson().dump(), &open).ok());
  ASSERT_TRUE(stream->Write(open));
  v1::StreamResponse opened;
  ASSERT_TRUE(stream->Read(&opened));
  ASSERT_TRUE(opened.has_opened());

  s.Signal(SIGTERM);
  HttpResponse r;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  do {
    r = Get(s.http_url("/v1/models"));
  } while (r.status == 200 && std::chrono::steady_clock::now() < give_up);
  EXPECT_EQ(r.status, 503) << r.body << r.error;
  const json body = json::parse(r.body, nullptr, false);
  EXPECT_EQ(body.value("code", -1), 14) << r.body;  // UNAVAILABLE
  EXPECT_NE(body.value("message", "").find("draining"), std::string::npos) << r.body;
  EXPECT_EQ(Get(s.metrics_url("/readyz")).status, 503);

  // The grace period ends the stream; then the process exits cleanly.
  while (stream->Read(&opened)) {
  }
  const grpc::Status finished = stream->Finish();
  EXPECT_FALSE(finished.ok());
  EXPECT_EQ(s.WaitExit(std::chrono::seconds(30)), 0) << s.Log();
}

TEST(TlsTest, GatewayServesHttpsWithTheServerCertificate) {
  TestCertificates certs;
  const absl::Status made = certs.Make();
  ASSERT_TRUE(made.ok()) << made;
  const std::string cert = certs.File("server.pem"), key = certs.File("server.key");
  auto server =
      ServerProcess::Start({.args = {"--tls-cert", cert, "--tls-key", key}, .http = true, .threads = 1});
  ASSERT_TRUE(server.ok()) << server.status();
  const ServerProcess& s = **server;
  const std::string base = "https://127.0.0.1:" + std::to_string(s.http_port());
  HttpRequest get;
  get.url = base + "/v1/models";
  get.ca_file = certs.File("ca.pem");
  HttpResponse r = Fetch(get);
  EXPECT_EQ(r.status, 200) << r.body << r.error;
  HttpRequest rank;
  rank.method = "POST";
  rank.url = base + "/v1/planner:rank";
  rank.body = RankJson().dump();
  rank.ca_file = certs.File("ca.pem");
  r = Fetch(rank);
  EXPECT_EQ(r.status, 200) << r.body << r.error;
  // Plaintext to the TLS port gets no API answer.
  EXPECT_NE(Get(s.http_url("/v1/models")).status, 200);
}

TEST(FlagsTest, HelpListsTheNewFlags) {
  std::string log;
  EXPECT_EQ(RunServerToExit({"--help"}, &log).value_or(-1), 0);
  for (const char* flag : {"--http-listen", "--http-port-file", "--http-threads", "--metrics-listen",
                           "--metrics-port-file", "--drain-delay-s"}) {
    EXPECT_NE(log.find(flag), std::string::npos) << flag << "\n" << log;
  }
}

TEST(FlagsTest, BadListenersAreRefused) {
  std::string log;
  EXPECT_EQ(
      RunServerToExit({"--listen", "127.0.0.1:0", "--metrics-listen", "", "--http-listen", "nowhere"}, &log)
          .value_or(-1),
      2);
  EXPECT_NE(log.find("http-listen: expected host:port"), std::string::npos) << log;
  EXPECT_EQ(
      RunServerToExit({"--listen", "127.0.0.1:0", "--metrics-listen", "", "--http-listen", "0.0.0.0:0"}, &log)
          .value_or(-1),
      2);
  EXPECT_NE(log.find("http-listen: refusing plaintext"), std::string::npos) << log;
  EXPECT_EQ(
      RunServerToExit({"--listen", "127.0.0.1:0", "--metrics-listen", "", "--http-port-file", "x"}, &log)
          .value_or(-1),
      2);
  EXPECT_NE(log.find("--http-port-file needs --http-listen"), std::string::npos) << log;
}

TEST(FlagsTest, MetricsPortInUseIsAnError) {
  auto first = ServerProcess::Start({.threads = 1});
  ASSERT_TRUE(first.ok()) << first.status();
  std::string log;
  const std::string taken = "127.0.0.1:" + std::to_string((*first)->metrics_port());
  EXPECT_EQ(RunServerToExit({"--listen", "127.0.0.1:0", "--no-calibrate", "--metrics-listen", taken}, &log)
                .value_or(-1),
            1);
  EXPECT_NE(log.find("metrics-listen: cannot bind " + taken), std::string::npos) << log;
}

}  // namespace
}  // namespace sparseplan::testing
