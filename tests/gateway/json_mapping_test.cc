// The gateway's JSON forms: strict parsing, complete printing, status bodies (google.rpc.Status with
// RetryInfo and BadRequest details), Retry-After; the HTTP codes; the field an error message names.
#include "server/json_mapping.h"

#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "server/error_text.h"
#include "server/status_mapping.h"
#include "sparseplan/v1/planner.pb.h"

namespace sparseplan::server {
namespace {

TEST(JsonMappingTest, ParsesBothNameStylesAndInt64Strings) {
  v1::RankRequest request;
  ASSERT_TRUE(
      ParseJsonBody(R"({"sessionId": "a", "settings": {"drop_ratio": 0.25, "seed": "18446744073709551615"},
                               "candidates": {"shape": ["4", "10", "2"]}})",
                    &request)
          .ok());
  EXPECT_EQ(request.session_id(), "a");
  EXPECT_FLOAT_EQ(request.settings().drop_ratio(), 0.25f);
  EXPECT_EQ(request.settings().seed(), 18446744073709551615ull);
  EXPECT_EQ(request.candidates().shape(1), 10);
}

TEST(JsonMappingTest, RejectsBadBodiesNamingTheProblem) {
  v1::RankRequest request;
  absl::Status st = ParseJsonBody("  \n", &request);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("empty"), absl::string_view::npos) << st;
  st = ParseJsonBody(R"({"settings": {"cem": {"horizonn": 3}}})", &request);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("horizonn"), absl::string_view::npos) << st;
  st = ParseJsonBody(R"({"sessionId": )", &request);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(st.message().rfind("request body: ", 0), 0u) << st;
  st = ParseJsonBody(R"([1, 2])", &request);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << st;
}

TEST(JsonMappingTest, BadBodiesEchoBoundedPrintableText) {
  v1::RankRequest request;
  // A 10 KB unknown key: the parser's message names it; what comes back is cut, with the size.
  const std::string key(10240, 'k');
  absl::Status st = ParseJsonBody("{\"" + key + "\": 1}", &request);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_LT(st.message().size(), 400u) << st.message().size();
  EXPECT_NE(st.message().find("kkkk"), absl::string_view::npos) << st;
  EXPECT_NE(st.message().find(" bytes)"), absl::string_view::npos) << st;
  // Bytes that are not UTF-8 inside a string: refused, and the message stays printable ASCII.
  st = ParseJsonBody(std::string("{\"sessionId\": \"ab\xff\xfe\"}"), &request);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << st;
  for (char c : st.message()) EXPECT_TRUE(c >= 0x20 && c < 0x7f) << st;
}

TEST(JsonMappingTest, PrintsDefaultsToo) {
  v1::RankResponse response;
  response.add_ranked()->set_cost(1.5f);  // index 0, a default
  response.mutable_best()->set_start_timestep(12);
  auto json = PrintJson(response);
  ASSERT_TRUE(json.ok()) << json.status();
  const auto j = nlohmann::json::parse(*json);
  EXPECT_EQ(j["ranked"][0]["index"], 0);
  EXPECT_EQ(j["best"]["startTimestep"], "12");
  EXPECT_EQ(j["modelVersion"], "");
}

TEST(JsonMappingTest, StatusBodyIsGoogleRpcStatusShaped) {
  const auto j = nlohmann::json::parse(StatusJson(absl::NotFoundError("model.name: no model 'x' is loaded")));
  EXPECT_EQ(j, nlohmann::json({{"code", 5},
                               {"message", "model.name: no model 'x' is loaded"},
                               {"details", nlohmann::json::array()}}));
  // Invalid UTF-8 from a client is replaced, not a crash.
  const auto k = nlohmann::json::parse(StatusJson(absl::InvalidArgumentError("bad \xff byte")));
  EXPECT_EQ(k["code"], 3);
}

TEST(JsonMappingTest, InvalidArgumentNamingAFieldCarriesBadRequest) {
  for (const auto code : {absl::StatusCode::kInvalidArgument, absl::StatusCode::kOutOfRange}) {
    const absl::Status st(code, "candidates.shape[1]: 7 actions per chunk must be a multiple of frameskip 5");
    const auto j = nlohmann::json::parse(StatusJson(st));
    EXPECT_EQ(j["code"], static_cast<int>(code));
    EXPECT_EQ(j["message"], std::string(st.message()));
    EXPECT_EQ(j["details"], nlohmann::json::parse(R"([{"@type": "type.googleapis.com/google.rpc.BadRequest",
                                         "fieldViolations": [{"field": "candidates.shape[1]",
                                           "description": "7 actions per chunk must be a multiple of frameskip 5"}]}])"));
  }
  // A header is named like a field.
  auto j = nlohmann::json::parse(StatusJson(absl::InvalidArgumentError("X-Deadline-Ms: expected a number")));
  EXPECT_EQ(j["details"][0]["fieldViolations"][0]["field"], "X-Deadline-Ms");
  // No field named: no BadRequest (a body that does not parse, a message without the "field: " form).
  for (const char* message : {"request body: invalid JSON", "query parameter 'x': not accepted",
                              "malformed HTTP request or incomplete body", ": empty field"}) {
    j = nlohmann::json::parse(StatusJson(absl::InvalidArgumentError(message)));
    EXPECT_EQ(j["details"], nlohmann::json::array()) << message;
  }
  // Other codes name fields too, but carry no BadRequest.
  j = nlohmann::json::parse(StatusJson(absl::NotFoundError("model.name: no model 'x' is loaded")));
  EXPECT_EQ(j["details"], nlohmann::json::array());
}

TEST(JsonMappingTest, RetryHintCarriesRetryInfo) {
  absl::Status st = absl::ResourceExhaustedError("planner queue is full (512 jobs); retry later");
  SetRetryAfterMs(st, 1500);
  const auto j = nlohmann::json::parse(StatusJson(st));
  EXPECT_EQ(j,
            nlohmann::json::parse(R"({"code": 8, "message": "planner queue is full (512 jobs); retry later",
      "details": [{"@type": "type.googleapis.com/google.rpc.RetryInfo", "retryDelay": "1.500s"}]})"));
  // Without a hint (a body over the size limit): no RetryInfo, a retry would not help.
  EXPECT_EQ(
      nlohmann::json::parse(StatusJson(absl::ResourceExhaustedError("request body: too large")))["details"],
      nlohmann::json::array());
}

TEST(JsonMappingTest, DurationsAsProtobufWritesThem) {
  EXPECT_EQ(DurationJson(0), "0s");
  EXPECT_EQ(DurationJson(10), "0.010s");
  EXPECT_EQ(DurationJson(1500), "1.500s");
  EXPECT_EQ(DurationJson(2000), "2s");
  EXPECT_EQ(DurationJson(10001), "10.001s");
}

TEST(StatusMappingTest, HttpCodes) {
  EXPECT_EQ(ToHttpStatus(absl::StatusCode::kInvalidArgument), 400);
  EXPECT_EQ(ToHttpStatus(absl::StatusCode::kOutOfRange), 400);
  EXPECT_EQ(ToHttpStatus(absl::StatusCode::kFailedPrecondition), 400);
  EXPECT_EQ(ToHttpStatus(absl::StatusCode::kResourceExhausted), 429);
  EXPECT_EQ(ToHttpStatus(absl::StatusCode::kNotFound), 404);
  EXPECT_EQ(ToHttpStatus(absl::StatusCode::kDataLoss), 500);
}

TEST(ErrorTextTest, FieldNamedByAMessage) {
  FieldAndProblem f = FieldNamedBy("history.observations[2].proprio: 3 values, the model needs 4");
  EXPECT_EQ(f.field, "history.observations[2].proprio");
  EXPECT_EQ(f.problem, "3 values, the model needs 4");
  f = FieldNamedBy("settings.cem.topk: 17 outside 1..16: see topk");  // the first ": " ends the field
  EXPECT_EQ(f.field, "settings.cem.topk");
  EXPECT_EQ(f.problem, "17 outside 1..16: see topk");
  for (const char* none : {"", "no colon here", "request body: x", "'quoted': x", "/models/a/model.json: x",
                           "9lives: x", "field:no space"}) {
    f = FieldNamedBy(none);
    EXPECT_EQ(f.field, "") << none;
    EXPECT_EQ(f.problem, "") << none;
  }
}

TEST(JsonMappingTest, RetryAfterRoundsUpToSeconds) {
  absl::Status st = absl::ResourceExhaustedError("queue full");
  EXPECT_EQ(RetryAfterSeconds(st), -1);
  for (auto [ms, seconds] : {std::pair{0, 0}, {1, 1}, {1000, 1}, {1001, 2}, {2500, 3}}) {
    SetRetryAfterMs(st, ms);
    EXPECT_EQ(RetryAfterSeconds(st), seconds) << ms;
  }
}

}  // namespace
}  // namespace sparseplan::server
