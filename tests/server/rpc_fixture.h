// RpcTest: the fixture of the RPC tests against the real binary. One sparseplan-server per test binary,
// started in SetUpTestSuite and stopped (expecting exit status 0) in TearDownTestSuite, serves a model
// repository holding "arm" version 1 (its stop.json: threshold 0.25); each test gets its own channel and
// Planner and Models stubs. The tests of one binary share that server and what they load into it, in
// declaration order.
#ifndef SPARSEPLAN_TESTS_SERVER_RPC_FIXTURE_H_
#define SPARSEPLAN_TESTS_SERVER_RPC_FIXTURE_H_

#include <gtest/gtest.h>

#include <fstream>
#include <memory>

#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {

class RpcTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    repo_ = new TempDir();
    // One model in the repository ("arm" version 1) and a second version to load at run time.
    ASSERT_TRUE(
        io::WriteModelBundle(*io::MakeRandomModelBundle(io::SmallConfig(), 21), repo_->File("arm/1")).ok());
    std::ofstream(repo_->File("arm/1") + "/stop.json") << R"({"threshold": 0.25, "arrived_pairs": 10})";
    auto server = ServerProcess::Start({.args = {"--threads", "2", "--model-repository", repo_->path()}});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = server->release();
  }
  static void TearDownTestSuite() {
    if (server_ != nullptr) {
      EXPECT_EQ(server_->Stop(), 0);
    }
    delete server_;
    delete repo_;
    server_ = nullptr;
    repo_ = nullptr;
  }
  void SetUp() override {
    ASSERT_NE(server_, nullptr);
    channel_ = Connect(server_->address());
    planner_ = v1::Planner::NewStub(channel_);
    models_ = v1::Models::NewStub(channel_);
  }

  static inline TempDir* repo_ = nullptr;
  static inline ServerProcess* server_ = nullptr;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Planner::Stub> planner_;
  std::unique_ptr<v1::Models::Stub> models_;
};

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_SERVER_RPC_FIXTURE_H_
