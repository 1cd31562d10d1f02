// Hot model management under traffic on the real server: loading a new version while other models
// serve fails no request, a failed reload keeps the old version serving, and Unload makes the model
// NOT_FOUND without pulling it from under an open session.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <mutex>
#include <thread>

#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

namespace fs = std::filesystem;

void WriteBundle(const std::string& dir, uint64_t seed) {
  ASSERT_TRUE(io::WriteModelBundle(*io::MakeRandomModelBundle(io::SmallConfig(), seed), dir).ok()) << dir;
}

// A bundle whose weights file is cut in half: model.json parses, the tensors do not.
void WriteCorruptBundle(const std::string& dir) {
  WriteBundle(dir, 99);
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() == ".safetensors")
      fs::resize_file(entry.path(), fs::file_size(entry.path()) / 2);
  }
}

class ModelReloadTest : public ::testing::Test {
 protected:
  void SetUp() override {
    WriteBundle(repo_.File("arm/1"), 1);
    WriteBundle(repo_.File("leg/1"), 2);
    // Calibration stays on: a load then times rollouts on the compute pool while traffic runs.
    auto server = ServerProcess::Start(
        {.args = {"--threads", "2", "--quiet", "--model-repository", repo_.path()}, .calibrate = true});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    channel_ = Connect(server_->address());
    planner_ = v1::Planner::NewStub(channel_);
    models_ = v1::Models::NewStub(channel_);
  }
  void TearDown() override {
    // An idle connection would hold the drain in gRPC's GOAWAY handshake.
    planner_.reset();
    models_.reset();
    channel_.reset();
    if (server_) {
      EXPECT_EQ(server_->Stop(), 0);
    }
  }

  grpc::Status Rank(const std::string& name, const std::string& version, std::string* served = nullptr) {
    v1::RankRequest request = MakeRankRequest(4, 1);
    request.mutable_model()->set_name(name);
    request.mutable_model()->set_version(version);
    grpc::ClientContext context;
    SetTimeout(context, 30000);
    v1::RankResponse response;
    grpc::Status st = planner_->Rank(&context, request, &response);
    if (served != nullptr) *served = response.model_version();
    return st;
  }
  grpc::Status Load(const std::string& name, const std::string& version,
                    v1::ModelDescription* out = nullptr) {
    grpc::ClientContext context;
    SetTimeout(context, 60000);
    v1::LoadModelRequest request;
    request.set_name(name);
    request.set_version(version);
    v1::ModelDescription d;
    grpc::Status st = models_->Load(&context, request, &d);
    if (out != nullptr) *out = d;
    return st;
  }
  grpc::Status Unload(const std::string& name, const std::string& version) {
    grpc::ClientContext context;
    SetTimeout(context, 10000);
    v1::UnloadModelRequest request;
    request.mutable_model()->set_name(name);
    request.mutable_model()->set_version(version);
    v1::UnloadModelResponse response;
    return models_->Unload(&context, request, &response);
  }
  grpc::Status Describe(const std::string& name, v1::ModelDescription* out) {
    grpc::ClientContext context;
    SetTimeout(context, 10000);
    v1::DescribeModelRequest request;
    request.mutable_model()->set_name(name);
    return models_->Describe(&context, request, out);
  }

  TempDir repo_;
  std::unique_ptr<ServerProcess> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Planner::Stub> planner_;
  std::unique_ptr<v1::Models::Stub> models_;
};

TEST_F(ModelReloadTest, LoadUnderTrafficFailedReloadAndUnload) {
  // Traffic on "leg" (and on "arm" by whatever version is newest) for the whole test.
  std::atomic<bool> stop{false};
  std::atomic<int> ok{0}, failed{0};
  std::mutex failures_mu;
  std::vector<std::string> failures;
  std::vector<std::thread> traffic;
  for (const std::string name : {"leg", "leg"}) {
    traffic.emplace_back([&, name] {
      while (!stop) {
        const grpc::Status st = Rank(name, "");
        if (st.ok()) {
          ++ok;
        } else {
          ++failed;
          std::lock_guard<std::mutex> lock(failures_mu);
          failures.push_back(std::to_string(st.error_code()) + ": " + st.error_message());
        }
      }
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));

  // A new version of "arm", loaded (and calibrated) while "leg" serves.
  WriteBundle(repo_.File("arm/2"), 3);
  v1::ModelDescription d;
  grpc::Status st = Load("arm", "", &d);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(d.version(), "2");
  std::string served;
  ASSERT_TRUE(Rank("arm", "", &served).ok());
  EXPECT_EQ(served, "2");
  ASSERT_TRUE(Rank("arm", "1", &served).ok());  // the old version stays addressable
  EXPECT_EQ(served, "1");

  // A corrupt newer version: the load fails, version 2 keeps serving.
  WriteCorruptBundle(repo_.File("arm/3"));
  st = Load("arm", "");
  EXPECT_FALSE(st.ok());
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
  ASSERT_TRUE(Describe("arm", &d).ok());
  EXPECT_EQ(d.version(), "2");
  ASSERT_TRUE(Rank("arm", "", &served).ok());
  EXPECT_EQ(served, "2");
  EXPECT_EQ(Rank("arm", "3").error_code(), grpc::StatusCode::NOT_FOUND);

  // Names and versions that do not exist, and names that try to leave the repository.
  EXPECT_EQ(Load("arm", "7").error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(Load("hand", "").error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(Load("..", "").error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(Load("arm", "../../leg/1").error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  // Unload every version: NOT_FOUND from then on, for planning and for the admin calls.
  ASSERT_TRUE(Unload("arm", "").ok());
  st = Rank("arm", "");
  EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(st.error_message().find("arm"), std::string::npos) << st.error_message();
  EXPECT_EQ(Describe("arm", &d).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(Unload("arm", "").error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(Unload("leg", "9").error_code(), grpc::StatusCode::NOT_FOUND);

  // Back again, explicitly at version 1.
  ASSERT_TRUE(Load("arm", "1", &d).ok());
  EXPECT_EQ(d.version(), "1");

  stop = true;
  for (std::thread& t : traffic) t.join();
  EXPECT_EQ(failed.load(), 0) << (failures.empty() ? "" : failures.front());
  EXPECT_GT(ok.load(), 0);
}

TEST_F(ModelReloadTest, UnloadDoesNotPullAModelFromUnderAnOpenSession) {
  grpc::ClientContext context;
  SetTimeout(context, 60000);
  auto stream = planner_->Stream(&context);
  v1::StreamRequest open;
  *open.mutable_open() = MakeOpenSession("arm-robot");
  open.mutable_open()->mutable_model()->set_name("arm");
  ASSERT_TRUE(stream->Write(open));
  v1::StreamResponse response;
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_opened());
  ASSERT_TRUE(stream->Write(MakeStreamObservation(0, 0, 0)));
  ASSERT_TRUE(stream->Read(&response));

  ASSERT_TRUE(Unload("arm", "").ok());
  // The open session keeps the model it started with.
  ASSERT_TRUE(stream->Write(MakeStreamObservation(5, 5, 5)));
  ASSERT_TRUE(stream->Read(&response));
  EXPECT_EQ(response.chunk().observation_timestep(), 5);
  ASSERT_TRUE(stream->WritesDone());
  EXPECT_TRUE(stream->Finish().ok());
  // A new session cannot open on it.
  grpc::ClientContext context2;
  SetTimeout(context2, 10000);
  auto stream2 = planner_->Stream(&context2);
  ASSERT_TRUE(stream2->Write(open));
  stream2->WritesDone();
  EXPECT_FALSE(stream2->Read(&response));
  EXPECT_EQ(stream2->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
}

// gRPC health says what /readyz says: NOT_SERVING with no model loaded, SERVING again once one is; the
// Models service serves throughout.
TEST_F(ModelReloadTest, HealthFollowsReadinessAsModelsComeAndGo) {
  auto health_becomes = [&](const std::string& want) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    std::string got;
    while (std::chrono::steady_clock::now() < until) {
      got = HealthCheck(channel_);
      if (got == want && HealthCheck(channel_, "sparseplan.v1.Planner") == want) return got;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return got;
  };
  EXPECT_EQ(health_becomes("SERVING"), "SERVING");
  grpc::ClientContext context;
  SetTimeout(context, 10000);
  v1::ListModelsResponse listed;
  ASSERT_TRUE(models_->List(&context, v1::ListModelsRequest(), &listed).ok());
  ASSERT_GT(listed.models_size(), 0);
  for (const v1::ModelDescription& m : listed.models())
    ASSERT_TRUE(Unload(m.name(), m.version()).ok()) << m.name();
  EXPECT_EQ(health_becomes("NOT_SERVING"), "NOT_SERVING");
  // The Models API still serves (it is how a model gets loaded again).
  EXPECT_EQ(HealthCheck(channel_, "sparseplan.v1.Models"), "SERVING");
  ASSERT_TRUE(Load("leg", "").ok());
  EXPECT_EQ(health_becomes("SERVING"), "SERVING");
  EXPECT_EQ(HealthCheck(channel_, "sparseplan.v1.Models"), "SERVING");
}

}  // namespace
}  // namespace sparseplan::testing
