// The bad-input table (tests/server/bad_input_table.h) over the JSON gateway: every Rank and Plan row,
// its request printed as JSON and POSTed, must get the row's code in a google.rpc.Status body, the HTTP
// status that code maps to, and the row's message; an INVALID_ARGUMENT row also a BadRequest detail
// naming the field its message starts with. Every such row can be written as JSON (a string that
// is not UTF-8 could not: the gateway's refusal of such bodies is in json_mapping_test). Stream is
// gRPC-only (the gateway answers 501). After the table, valid Rank and Plan requests still succeed.
#include <string>

#include "absl/status/status.h"
#include "google/protobuf/util/json_util.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "server/status_mapping.h"
#include "tests/gateway/http_client.h"
#include "tests/server/bad_input_table.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

class GatewayBadInputTest : public ::testing::TestWithParam<Row> {
 protected:
  static void SetUpTestSuite() {
    auto server = ServerProcess::Start({.args = {"--quiet"}, .http = true, .threads = 1});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server).release();
  }
  static void TearDownTestSuite() {
    if (server_ == nullptr) return;
    Inputs valid;
    EXPECT_EQ(Send(Rpc::kRank, valid).status, 200);
    EXPECT_EQ(Send(Rpc::kPlan, valid).status, 200);
    delete server_;
    server_ = nullptr;
  }
  // The row's request as JSON on its route (a request JSON cannot carry fails the test).
  static HttpResponse Send(Rpc rpc, const Inputs& in) {
    std::string body;
    const google::protobuf::Message& message =
        rpc == Rpc::kRank ? static_cast<const google::protobuf::Message&>(in.rank) : in.plan;
    const auto st = google::protobuf::util::MessageToJsonString(message, &body);
    EXPECT_TRUE(st.ok()) << "not expressible as JSON: " << st.ToString();
    return Post(server_->http_url(rpc == Rpc::kRank ? "/v1/planner:rank" : "/v1/planner:plan"), body);
  }

  static ServerProcess* server_;
};
ServerProcess* GatewayBadInputTest::server_ = nullptr;

TEST_P(GatewayBadInputTest, IsRefusedWithTheFieldNamed) {
  ASSERT_NE(server_, nullptr);
  const Row& row = GetParam();
  Inputs inputs;
  row.mutate(inputs);
  const HttpResponse r = Send(row.rpc, inputs);
  EXPECT_EQ(r.status, server::ToHttpStatus(static_cast<absl::StatusCode>(row.code))) << r.body << r.error;
  const nlohmann::json j = nlohmann::json::parse(r.body, nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(j.is_discarded()) << "not JSON: " << r.body;
  EXPECT_EQ(j.value("code", -1), static_cast<int>(row.code)) << r.body;
  const std::string message = j.value("message", "");
  EXPECT_NE(message.find(row.message), std::string::npos)
      << "message: '" << message << "'\nexpected to contain: '" << row.message << "'";
  // Every refused argument names its field: the message is "<field>: <problem>", and the body says the
  // same as a google.rpc.BadRequest field violation.
  const nlohmann::json& details = j["details"];
  ASSERT_TRUE(details.is_array()) << r.body;
  if (row.code != Code::INVALID_ARGUMENT) return;
  ASSERT_EQ(details.size(), 1u) << r.body;
  EXPECT_EQ(details[0].value("@type", ""), "type.googleapis.com/google.rpc.BadRequest") << r.body;
  const nlohmann::json& violation = details[0]["fieldViolations"][0];
  EXPECT_EQ(violation.value("field", "") + ": " + violation.value("description", ""), message) << r.body;
}

std::vector<Row> UnaryRows() {
  std::vector<Row> rows;
  for (Row& r : BadInputRows()) {
    if (r.rpc != Rpc::kStream) rows.push_back(std::move(r));
  }
  return rows;
}

INSTANTIATE_TEST_SUITE_P(Table, GatewayBadInputTest, ::testing::ValuesIn(UnaryRows()),
                         [](const ::testing::TestParamInfo<Row>& info) {
                           return std::string(info.param.name);
                         });

}  // namespace
}  // namespace sparseplan::testing
