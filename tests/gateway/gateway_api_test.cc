// The JSON gateway against the real sparseplan-server binary: routes, the JSON mapping, auth, limits,
// deadlines, error bodies (google.rpc.Status with BadRequest details), and parity with the same calls over
// gRPC.
#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>
#include <vector>

#include "google/protobuf/util/json_util.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "sparseplan/v1/models.grpc.pb.h"
#include "sparseplan/v1/planner.grpc.pb.h"
#include "tests/gateway/api_requests.h"
#include "tests/gateway/http_client.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

using nlohmann::json;

std::vector<std::string> Key(const std::string& key) { return {"x-api-key: " + key}; }

json Body(const HttpResponse& r) {
  json j = json::parse(r.body, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(j.is_discarded()) << "not JSON: " << r.body;
  return j;
}

// Expects a google.rpc.Status error body ({"code", "message", "details"}) with `code` and returns it.
json ExpectStatus(const HttpResponse& r, long http_status, int code) {
  EXPECT_EQ(r.status, http_status) << r.body << r.error;
  EXPECT_EQ(r.headers.count("content-type") ? r.headers.at("content-type") : "", "application/json");
  const json j = Body(r);
  EXPECT_EQ(j.value("code", -1), code) << r.body;
  EXPECT_FALSE(j.value("message", "").empty()) << r.body;
  EXPECT_TRUE(j.contains("details") && j["details"].is_array()) << r.body;
  EXPECT_EQ(j.size(), 3u) << "only google.rpc.Status's fields: " << r.body;
  return j;
}

// ExpectStatus's message.
std::string ExpectError(const HttpResponse& r, long http_status, int code) {
  return ExpectStatus(r, http_status, code).value("message", "");
}

class GatewayApiTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto server = ServerProcess::Start(
        {.args = {"--api-key", kPlanningKey, "--admin-key", kAdminKey, "--max-message-bytes", "131072"},
         .http = true,
         .threads = 1});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server).release();
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  void SetUp() override { ASSERT_NE(server_, nullptr); }

  static std::string Url(const std::string& path) { return server_->http_url(path); }
  static HttpResponse Rank(const json& body, const std::string& key = kPlanningKey) {
    return Post(Url("/v1/planner:rank"), body.dump(), Key(key));
  }

  static ServerProcess* server_;
};
ServerProcess* GatewayApiTest::server_ = nullptr;

TEST_F(GatewayApiTest, RankReturnsRankedCandidates) {
  const HttpResponse r = Rank(RankJson(/*K=*/4, /*H=*/2));
  ASSERT_EQ(r.status, 200) << r.body << r.error;
  EXPECT_EQ(r.headers.at("content-type"), "application/json");
  const json j = Body(r);
  ASSERT_EQ(j["ranked"].size(), 4u) << r.body;
  std::vector<bool> seen(4, false);
  for (size_t i = 0; i < 4; ++i) {
    const int index = j["ranked"][i]["index"];  // printed even when 0
    ASSERT_GE(index, 0);
    ASSERT_LT(index, 4);
    seen[index] = true;
    if (i > 0) {
      EXPECT_LE(j["ranked"][i - 1]["cost"].get<double>(), j["ranked"][i]["cost"].get<double>());
    }
  }
  EXPECT_EQ(std::count(seen.begin(), seen.end(), true), 4);
  EXPECT_EQ(j["best"]["candidateIndex"], j["ranked"][0]["index"]);
  EXPECT_EQ(j["best"]["startTimestep"], "0");  // int64 as a string
  EXPECT_EQ(j["best"]["actions"]["shape"], json({"10", "2"}));
  EXPECT_EQ(j["best"]["actions"]["values"].size(), 20u);
  EXPECT_EQ(j["modelVersion"], "1");
  EXPECT_EQ(j["imagination"]["tokensTotal"], 64);
  EXPECT_NEAR(j["imagination"]["dropRatio"].get<double>(), 0.5, 1e-6);
  EXPECT_GT(j["timings"]["totalMs"].get<double>(), 0.0);
}

TEST_F(GatewayApiTest, RankAcceptsProtoFieldNames) {
  json body = RankJson();
  body["settings"] = {{"drop_ratio", 0.25}, {"seed", "1"}};
  body["session_id"] = "robot-7";
  const HttpResponse r = Rank(body);
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_NEAR(Body(r)["imagination"]["dropRatio"].get<double>(), 0.25, 1e-6);
}

TEST_F(GatewayApiTest, PlanReturnsChunk) {
  const HttpResponse r = Post(Url("/v1/planner:plan"), PlanJson(/*iterations=*/2).dump(), Key(kPlanningKey));
  ASSERT_EQ(r.status, 200) << r.body << r.error;
  const json j = Body(r);
  EXPECT_EQ(j["chunk"]["actions"]["shape"], json({"10", "2"}));
  EXPECT_EQ(j["chunk"]["candidateIndex"], -1);
  EXPECT_EQ(j["iterationBestCosts"].size(), 2u);
}

TEST_F(GatewayApiTest, MalformedJsonIs400WithMessage) {
  const HttpResponse r = Post(Url("/v1/planner:rank"), R"({"model": {"name": "default")", Key(kPlanningKey));
  const json j = ExpectStatus(r, 400, 3);
  const std::string message = j["message"];
  EXPECT_EQ(message.rfind("request body: ", 0), 0u) << message;
  EXPECT_GT(message.size(), std::string("request body: ").size()) << message;
  EXPECT_EQ(j["details"], json::array()) << "the parser's message names no field of the request";
}

TEST_F(GatewayApiTest, UnknownFieldIs400NamingIt) {
  json body = RankJson();
  body["settings"]["bogusKnob"] = 3;
  const std::string message = ExpectError(Rank(body), 400, 3);
  EXPECT_NE(message.find("bogusKnob"), std::string::npos) << message;
}

TEST_F(GatewayApiTest, WrongTypeIs400NamingField) {
  json body = RankJson();
  body["history"]["observations"][0]["timestep"] = "soon";
  const std::string message = ExpectError(Rank(body), 400, 3);
  EXPECT_NE(message.find("timestep"), std::string::npos) << message;
}

TEST_F(GatewayApiTest, EmptyBodyIs400) {
  const std::string message = ExpectError(Post(Url("/v1/planner:rank"), "", Key(kPlanningKey)), 400, 3);
  EXPECT_NE(message.find("empty"), std::string::npos) << message;
}

TEST_F(GatewayApiTest, ValidationErrorNamesFieldAndCarriesBadRequest) {
  json body = RankJson();
  body["candidates"]["shape"] = {"4", "7", "2"};  // 56 values, but the body has 80
  const json j = ExpectStatus(Rank(body), 400, 3);
  const std::string message = j["message"];
  EXPECT_EQ(message, "candidates.values: 80 values, shape needs 56");
  ASSERT_EQ(j["details"].size(), 1u) << j.dump();
  EXPECT_EQ(j["details"][0], json::parse(R"({"@type": "type.googleapis.com/google.rpc.BadRequest",
      "fieldViolations": [{"field": "candidates.values", "description": "80 values, shape needs 56"}]})"));
  // The header is named the same way.
  std::vector<std::string> headers = Key(kPlanningKey);
  headers.push_back("X-Deadline-Ms: soon");
  const json d = ExpectStatus(Post(Url("/v1/planner:rank"), RankJson().dump(), headers), 400, 3);
  EXPECT_EQ(d["details"][0]["fieldViolations"][0]["field"], "X-Deadline-Ms") << d.dump();
}

TEST_F(GatewayApiTest, UnknownModelIs404) {
  const json j = ExpectStatus(Rank(RankJson(4, 2, "no-such-model")), 404, 5);
  std::string message = j["message"];
  EXPECT_NE(message.find("no-such-model"), std::string::npos) << message;
  EXPECT_EQ(j["details"], json::array());  // BadRequest is for INVALID_ARGUMENT only
  message = ExpectError(Get(Url("/v1/models/no-such-model"), Key(kPlanningKey)), 404, 5);
  EXPECT_NE(message.find("no-such-model"), std::string::npos) << message;
}

TEST_F(GatewayApiTest, ListAndDescribeModels) {
  HttpResponse r = Get(Url("/v1/models"), Key(kPlanningKey));
  ASSERT_EQ(r.status, 200) << r.body;
  json j = Body(r);
  ASSERT_EQ(j["models"].size(), 1u) << r.body;
  EXPECT_EQ(j["models"][0]["name"], "default");
  EXPECT_EQ(j["models"][0]["state"], "READY");
  EXPECT_EQ(j["models"][0]["imageSize"], 64);

  r = Get(Url("/v1/models/default?version=1"), Key(kPlanningKey));
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(Body(r)["version"], "1");
  ExpectError(Get(Url("/v1/models/default?version=9"), Key(kPlanningKey)), 404, 5);
  const std::string message =
      ExpectError(Get(Url("/v1/models/default?versoin=1"), Key(kPlanningKey)), 400, 3);
  EXPECT_NE(message.find("versoin"), std::string::npos) << message;
}

TEST_F(GatewayApiTest, MissingOrUnknownKeyIs401) {
  ExpectError(Post(Url("/v1/planner:rank"), RankJson().dump()), 401, 16);
  ExpectError(Rank(RankJson(), "not-a-key"), 401, 16);
  ExpectError(Get(Url("/v1/models")), 401, 16);
  const HttpResponse bearer = Get(Url("/v1/models"), {std::string("Authorization: Bearer ") + kPlanningKey});
  EXPECT_EQ(bearer.status, 200) << bearer.body;
}

TEST_F(GatewayApiTest, PlanningKeyOnLoadIs403) {
  ExpectError(Post(Url("/v1/models:load"), R"({"name": "default"})", Key(kPlanningKey)), 403, 7);
  ExpectError(Post(Url("/v1/models:unload"), R"({"model": {"name": "default"}})", Key(kPlanningKey)), 403, 7);
  // The admin key passes auth; this server has no repository to load from: FAILED_PRECONDITION, which
  // is 400 over HTTP (google.rpc's mapping).
  ExpectError(Post(Url("/v1/models:load"), R"({"name": "default"})", Key(kAdminKey)), 400, 9);
  ExpectError(Post(Url("/v1/models:unload"), R"({"model": {"name": "absent"}})", Key(kAdminKey)), 404, 5);
}

TEST_F(GatewayApiTest, OversizedBodyIs413) {
  json body = RankJson();
  body["sessionId"] = std::string(200000, 'x');  // the server allows 131072 bytes
  const json j = ExpectStatus(Rank(body), 413, 8);
  EXPECT_NE(j["message"].get<std::string>().find("131072"), std::string::npos) << j.dump();
  EXPECT_EQ(j["details"], json::array()) << "no RetryInfo: the same body would be refused again";
}

TEST_F(GatewayApiTest, DeadlineHeader) {
  std::vector<std::string> headers = Key(kPlanningKey);
  headers.push_back("X-Deadline-Ms: soon");
  const std::string message = ExpectError(Post(Url("/v1/planner:rank"), RankJson().dump(), headers), 400, 3);
  EXPECT_NE(message.find("X-Deadline-Ms"), std::string::npos) << message;

  // 1 ms cannot cover 20 CEM iterations: a later iteration's job expires in the queue.
  headers.back() = "X-Deadline-Ms: 1";
  ExpectError(Post(Url("/v1/planner:plan"), PlanJson(/*iterations=*/20, /*samples=*/64).dump(), headers), 504,
              4);
  headers.back() = "X-Deadline-Ms: 60000";
  EXPECT_EQ(Post(Url("/v1/planner:rank"), RankJson().dump(), headers).status, 200);
}

TEST_F(GatewayApiTest, UnknownRoutesAndMethods) {
  std::string message = ExpectError(Get(Url("/v2/nothing")), 404, 5);
  EXPECT_NE(message.find("/v2/nothing"), std::string::npos) << message;
  const HttpResponse r = Get(Url("/v1/planner:rank"), Key(kPlanningKey));
  ExpectError(r, 405, 12);
  EXPECT_EQ(r.headers.count("allow") ? r.headers.at("allow") : "", "POST");
  message = ExpectError(Post(Url("/v1/planner:stream"), "{}", Key(kPlanningKey)), 501, 12);
  EXPECT_NE(message.find("gRPC"), std::string::npos) << message;
}

// The identical request over gRPC and over HTTP fails with the same code and message.
class TransportParityTest : public GatewayApiTest {
 protected:
  struct Outcome {
    int code;
    std::string message;
  };
  static Outcome OverGrpc(const std::string& method, const json& body, const std::string& key) {
    auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->grpc_port()),
                                       grpc::InsecureChannelCredentials());
    grpc::ClientContext context;
    if (!key.empty()) context.AddMetadata("x-api-key", key);
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    grpc::Status status;
    if (method == "rank") {
      v1::RankRequest request;
      v1::RankResponse response;
      EXPECT_TRUE(google::protobuf::util::JsonStringToMessage(body.dump(), &request).ok());
      status = v1::Planner::NewStub(channel)->Rank(&context, request, &response);
    } else {
      v1::LoadModelRequest request;
      v1::ModelDescription response;
      EXPECT_TRUE(google::protobuf::util::JsonStringToMessage(body.dump(), &request).ok());
      status = v1::Models::NewStub(channel)->Load(&context, request, &response);
    }
    return {static_cast<int>(status.error_code()), status.error_message()};
  }
  static void ExpectSame(const std::string& method, const json& body, const std::string& key,
                         long http_status) {
    const Outcome grpc = OverGrpc(method, body, key);
    const std::string path = method == "rank" ? "/v1/planner:rank" : "/v1/models:load";
    const HttpResponse r = Post(Url(path), body.dump(), key.empty() ? std::vector<std::string>{} : Key(key));
    EXPECT_EQ(r.status, http_status) << r.body;
    const json j = Body(r);
    EXPECT_NE(grpc.code, 0);
    EXPECT_EQ(j.value("code", -1), grpc.code) << r.body;
    EXPECT_EQ(j.value("message", ""), grpc.message);
  }
};

TEST_F(TransportParityTest, SameCodeAndMessageOnBothTransports) {
  json no_history = RankJson();
  no_history["history"]["observations"] = json::array();
  ExpectSame("rank", no_history, kPlanningKey, 400);
  json bad_proprio = RankJson();
  bad_proprio["goal"]["proprio"] = {1.0, 2.0};
  ExpectSame("rank", bad_proprio, kPlanningKey, 400);
  ExpectSame("rank", RankJson(4, 2, "no-such-model"), kPlanningKey, 404);
  // Echoed input is bounded on both transports (a 10 KB name is cut to 64 bytes and its size).
  ExpectSame("rank", RankJson(4, 2, std::string(10240, 'm')), kPlanningKey, 404);
  json huge_proprio = RankJson();
  huge_proprio["goal"]["proprio"] = {1e38, 0.0, 0.0, 0.0};
  ExpectSame("rank", huge_proprio, kPlanningKey, 400);
  json spaced = RankJson();
  json second = spaced["history"]["observations"][0];
  second["timestep"] = "7";
  spaced["history"]["observations"].push_back(second);
  ExpectSame("rank", spaced, kPlanningKey, 400);
  ExpectSame("rank", RankJson(), "", 401);
  ExpectSame("load", {{"name", "default"}}, kPlanningKey, 403);
}

}  // namespace
}  // namespace sparseplan::testing
