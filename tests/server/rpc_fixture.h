// RpcTest: the fixture of the RPC tests against the real binary. One sparseplan-server per test binary,
// started in SetUpTestSuite and stopped (expecting exit status 0) in TearDownTestSuite, serves a model
// repository holding "arm" version 1 (its stop.json: threshold 0.25); each test gets its own channel and
// Planner and Models stubs. The tests of one binary share that server and what they load into it, in
// declaration order.
#ifndef SPARSEPLAN_TESTS_SERVER_RPC_FIXTURE_H_
#define SPARSEPLAN_TESTS_SERVER_RPC_FIXTURE_H_

#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <memory>

#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {

// One sparseplan-server per test binary over a model repository that `populate` fills (a TempDir), started
// by a suite's SetUpTestSuite and stopped (expecting exit status 0) by its TearDownTestSuite.
class RepositoryServerTest : public ::testing::Test {
 protected:
  static void StartServer(const std::function<void(TempDir&)>& populate, bool calibrate) {
    repo_ = new TempDir();
    populate(*repo_);
    auto server = ServerProcess::Start(
        {.args = {"--threads", "2", "--model-repository", repo_->path()}, .calibrate = calibrate});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = server->release();
  }
  static void StopServer() {
    if (server_ != nullptr) {
      EXPECT_EQ(server_->Stop(), 0);
    }
    delete server_;
    delete repo_;
    server_ = nullptr;
    repo_ = nullptr;
  }
  // Ends a Stream from the client side: WritesDone, no further message, an OK status.
  template <typename Stream>
  static void EndStream(Stream& stream) {
    ASSERT_TRUE(stream.WritesDone());
    v1::StreamResponse response;
    EXPECT_FALSE(stream.Read(&response));
    const grpc::Status st = stream.Finish();
    EXPECT_TRUE(st.ok()) << st.error_message();
  }

  static inline TempDir* repo_ = nullptr;
  static inline ServerProcess* server_ = nullptr;
};

class RpcTest : public RepositoryServerTest {
 protected:
  static void SetUpTestSuite() {
    // One model in the repository ("arm" version 1) and a second version to load at run time.
    StartServer(
        [](TempDir& repo) {
          ASSERT_TRUE(
              io::WriteModelBundle(*io::MakeRandomModelBundle(io::SmallConfig(), 21), repo.File("arm/1"))
                  .ok());
          std::ofstream(repo.File("arm/1") + "/stop.json") << R"({"threshold": 0.25, "arrived_pairs": 10})";
        },
        /*calibrate=*/false);
  }
  static void TearDownTestSuite() { StopServer(); }
  void SetUp() override {
    ASSERT_NE(server_, nullptr);
    channel_ = Connect(server_->address());
    planner_ = v1::Planner::NewStub(channel_);
    models_ = v1::Models::NewStub(channel_);
  }

  // Models.Describe of the latest "arm" version, within 5 s.
  grpc::Status DescribeArm(v1::ModelDescription* d) {
    grpc::ClientContext context;
    SetTimeout(context, 5000);
    v1::DescribeModelRequest request;
    request.mutable_model()->set_name("arm");
    return models_->Describe(&context, request, d);
  }

  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Planner::Stub> planner_;
  std::unique_ptr<v1::Models::Stub> models_;
};

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_SERVER_RPC_FIXTURE_H_
