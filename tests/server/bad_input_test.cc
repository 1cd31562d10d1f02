// Table-driven bad input against the real server over gRPC (the table: bad_input_table.h). After the whole
// table the server is still healthy and valid requests still succeed.
#include <grpcpp/generic/generic_stub.h>
#include <gtest/gtest.h>

#include <functional>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "tests/server/bad_input_table.h"
#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

class BadInputTest : public ::testing::TestWithParam<Row> {
 protected:
  static void SetUpTestSuite() {
    auto server = ServerProcess::Start({.args = {"--threads", "2", "--quiet"}});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = server->release();
  }
  // After every row: the server is healthy and valid Rank, Plan and Stream requests succeed.
  static void TearDownTestSuite() {
    if (server_ == nullptr) return;
    auto channel = Connect(server_->address());
    EXPECT_EQ(HealthCheck(channel), "SERVING");
    Inputs valid;
    EXPECT_TRUE(Call(channel, Rpc::kRank, valid).ok());
    EXPECT_TRUE(Call(channel, Rpc::kPlan, valid).ok());
    EXPECT_TRUE(Call(channel, Rpc::kStream, valid).ok());
    channel.reset();  // an idle connection would hold the drain in gRPC's GOAWAY handshake
    EXPECT_EQ(server_->Stop(), 0);
    delete server_;
    server_ = nullptr;
  }

  static grpc::Status Call(const std::shared_ptr<grpc::Channel>& channel, Rpc rpc, const Inputs& in) {
    auto stub = v1::Planner::NewStub(channel);
    grpc::ClientContext context;
    SetTimeout(context, 20000);
    switch (rpc) {
      case Rpc::kRank: {
        v1::RankResponse response;
        return stub->Rank(&context, in.rank, &response);
      }
      case Rpc::kPlan: {
        v1::PlanResponse response;
        return stub->Plan(&context, in.plan, &response);
      }
      case Rpc::kStream: {
        auto stream = stub->Stream(&context);
        for (const v1::StreamRequest& r : in.stream) {
          if (!stream->Write(r)) break;
        }
        stream->WritesDone();
        v1::StreamResponse response;
        while (stream->Read(&response)) {
        }
        return stream->Finish();
      }
    }
    return grpc::Status(grpc::StatusCode::INTERNAL, "unreachable");
  }

  static ServerProcess* server_;
};
ServerProcess* BadInputTest::server_ = nullptr;

TEST_P(BadInputTest, IsRefusedWithTheFieldNamed) {
  ASSERT_NE(server_, nullptr);
  const Row& row = GetParam();
  Inputs inputs;
  row.mutate(inputs);
  const grpc::Status st = Call(Connect(server_->address()), row.rpc, inputs);
  EXPECT_EQ(st.error_code(), row.code) << st.error_message();
  EXPECT_NE(st.error_message().find(row.message), std::string::npos)
      << "message: '" << st.error_message() << "'\nexpected to contain: '" << row.message << "'";
}

INSTANTIATE_TEST_SUITE_P(Table, BadInputTest, ::testing::ValuesIn(BadInputRows()),
                         [](const ::testing::TestParamInfo<Row>& info) {
                           return std::string(info.param.name);
                         });

// Bytes sent as a unary request without a stub: `method` is "/package.Service/Method".
grpc::Status CallRaw(const std::shared_ptr<grpc::Channel>& channel, const std::string& method,
                     const std::string& bytes) {
  grpc::GenericStub stub(channel);
  grpc::ClientContext context;
  SetTimeout(context, 20000);
  grpc::CompletionQueue cq;
  grpc::Slice slice(bytes);
  grpc::ByteBuffer request(&slice, 1), response;
  auto call = stub.PrepareUnaryCall(&context, method, request, &cq);
  call->StartCall();
  grpc::Status status;
  call->Finish(&response, &status, reinterpret_cast<void*>(1));
  void* tag = nullptr;
  bool ok = false;
  EXPECT_TRUE(cq.Next(&tag, &ok));
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
  return status;
}

TEST_F(BadInputTest, UndecodableRequestsGetInvalidArgumentWithAMessage) {
  ASSERT_NE(server_, nullptr);
  auto channel = Connect(server_->address());
  // A valid Rank request followed by a second ModelRef (field 1) whose name is not UTF-8: protobuf
  // merges it and refuses the string.
  std::string bad_utf8;
  ASSERT_TRUE(MakeRankRequest(4, 1).SerializeToString(&bad_utf8));
  bad_utf8 += std::string(
      "\x0a\x07\x0a\x05"
      "ab\xff"
      "cd",
      9);
  const std::string garbage = "\xff\xff\xff\xff garbage that is no protobuf";
  for (const std::string& method :
       {std::string("/sparseplan.v1.Planner/Rank"), std::string("/sparseplan.v1.Planner/Plan"),
        std::string("/sparseplan.v1.Models/Describe")}) {
    for (const std::string* bytes : std::vector<const std::string*>{&bad_utf8, &garbage}) {
      if (bytes == &bad_utf8 && method != "/sparseplan.v1.Planner/Rank") continue;
      const grpc::Status st = CallRaw(channel, method, *bytes);
      EXPECT_EQ(st.error_code(), Code::INVALID_ARGUMENT) << method << ": " << st.error_message();
      EXPECT_NE(st.error_message().find("does not parse as " + method), std::string::npos)
          << st.error_message();
    }
  }
  // A valid request through the same path still works: the rewrite is for unparsed requests only.
  std::string valid;
  ASSERT_TRUE(MakeRankRequest(4, 1).SerializeToString(&valid));
  EXPECT_TRUE(CallRaw(channel, "/sparseplan.v1.Planner/Rank", valid).ok());
}

// A Stream call whose messages are raw bytes: each is written in turn and its reply read; the call's status.
grpc::Status StreamRaw(const std::shared_ptr<grpc::Channel>& channel,
                       const std::vector<std::string>& messages) {
  grpc::GenericStub stub(channel);
  grpc::ClientContext context;
  SetTimeout(context, 20000);
  grpc::CompletionQueue cq;
  auto call = stub.PrepareCall(&context, "/sparseplan.v1.Planner/Stream", &cq);
  auto wait = [&cq](intptr_t want) {
    void* tag = nullptr;
    bool ok = false;
    EXPECT_TRUE(cq.Next(&tag, &ok));
    EXPECT_EQ(tag, reinterpret_cast<void*>(want));
    return ok;
  };
  call->StartCall(reinterpret_cast<void*>(1));
  wait(1);
  for (const std::string& m : messages) {
    grpc::Slice slice(m);
    grpc::ByteBuffer message(&slice, 1), reply;
    call->Write(message, reinterpret_cast<void*>(2));
    if (!wait(2)) break;
    call->Read(&reply, reinterpret_cast<void*>(3));
    if (!wait(3)) break;  // the server ended the stream
  }
  call->WritesDone(reinterpret_cast<void*>(5));
  wait(5);
  grpc::Status status;
  call->Finish(&status, reinterpret_cast<void*>(4));
  wait(4);
  cq.Shutdown();
  void* tag = nullptr;
  bool ok = false;
  while (cq.Next(&tag, &ok)) {
  }
  return status;
}

TEST_F(BadInputTest, UndecodableStreamMessagesEndTheStreamWithInvalidArgument) {
  ASSERT_NE(server_, nullptr);
  auto channel = Connect(server_->address());
  const std::string garbage = "\xff\xff\xff\xff garbage that is no protobuf";
  v1::StreamRequest open;
  *open.mutable_open() = MakeOpenSession("abcde");
  std::string valid_open, bad_utf8;
  ASSERT_TRUE(open.SerializeToString(&valid_open));
  bad_utf8 = valid_open;
  const size_t at = bad_utf8.find("abcde");
  ASSERT_NE(at, std::string::npos);
  bad_utf8[at + 2] = '\xff';  // the session id is no longer UTF-8
  for (const std::string* first : std::vector<const std::string*>{&garbage, &bad_utf8}) {
    const grpc::Status st = StreamRaw(channel, {*first});
    EXPECT_EQ(st.error_code(), Code::INVALID_ARGUMENT) << st.error_message();
    EXPECT_NE(
        st.error_message().find("stream: the first message does not parse as sparseplan.v1.StreamRequest"),
        std::string::npos)
        << st.error_message();
  }
  // After a valid open and observation, an undecodable message ends the stream (not OK).
  std::string observation;
  ASSERT_TRUE(MakeStreamObservation(0, 0, 0).SerializeToString(&observation));
  const grpc::Status st = StreamRaw(channel, {valid_open, observation, garbage});
  EXPECT_EQ(st.error_code(), Code::INVALID_ARGUMENT) << st.error_message();
  EXPECT_NE(st.error_message().find("stream: a message does not parse"), std::string::npos)
      << st.error_message();
  // The same stream without the garbage ends OK when the client half-closes.
  EXPECT_TRUE(StreamRaw(channel, {valid_open, observation}).ok());
}

TEST(BadInputTableTest, HasAtLeastThirtyRowsWithDistinctNames) {
  const std::vector<Row> rows = BadInputRows();
  EXPECT_GE(rows.size(), 30u);
  std::set<std::string> names;
  for (const Row& r : rows) names.insert(r.name);
  EXPECT_EQ(names.size(), rows.size());
}

}  // namespace
}  // namespace sparseplan::testing
