// The gateway's JSON forms: strict parsing, complete printing, status bodies, Retry-After.
#include "server/json_mapping.h"

#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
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
  EXPECT_EQ(j,
            nlohmann::json(
                {{"code", 5}, {"message", "model.name: no model 'x' is loaded"}, {"status", "NOT_FOUND"}}));
  // Invalid UTF-8 from a client is replaced, not a crash.
  const auto k = nlohmann::json::parse(StatusJson(absl::InvalidArgumentError("bad \xff byte")));
  EXPECT_EQ(k["code"], 3);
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
