// The services beside the Planner against the real binary: Models.* (list, describe, load, unload, and a
// model whose stop.json is unusable), grpc.health.v1.Health/Check, v1alpha server reflection, and the
// JSON log line of each RPC.
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "google/protobuf/descriptor.pb.h"
#include "grpc/reflection/v1alpha/reflection.grpc.pb.h"
#include "tests/server/request_builders.h"
#include "tests/server/rpc_fixture.h"

namespace sparseplan::testing {
namespace {

namespace refl = grpc::reflection::v1alpha;

TEST_F(RpcTest, ModelWithAnUnusableStopFileIsNotLoaded) {
  ASSERT_TRUE(
      io::WriteModelBundle(*io::MakeRandomModelBundle(io::SmallConfig(), 23), repo_->File("badstop/1")).ok());
  std::ofstream(repo_->File("badstop/1") + "/stop.json") << R"({"threshold": "low"})";
  grpc::ClientContext context;
  SetTimeout(context, 30000);
  v1::LoadModelRequest request;
  request.set_name("badstop");
  v1::ModelDescription d;
  const grpc::Status st = models_->Load(&context, request, &d);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
  EXPECT_NE(st.error_message().find("stop.json"), std::string::npos) << st.error_message();
}

TEST_F(RpcTest, ModelsListDescribeLoadUnload) {
  {
    grpc::ClientContext context;
    SetTimeout(context, 5000);
    v1::ListModelsResponse list;
    ASSERT_TRUE(models_->List(&context, {}, &list).ok());
    std::set<std::string> names;
    for (const auto& m : list.models()) names.insert(m.name() + "/" + m.version());
    EXPECT_TRUE(names.count("default/1"));
    EXPECT_TRUE(names.count("arm/1"));
  }
  {
    v1::ModelDescription d;
    ASSERT_TRUE(DescribeArm(&d).ok());
    EXPECT_EQ(d.version(), "1");
    EXPECT_EQ(d.state(), "READY");
    EXPECT_EQ(d.image_size(), kImageSize);
    EXPECT_EQ(d.num_patches(), 64);
    EXPECT_EQ(d.num_hist(), kNumHist);
    EXPECT_EQ(d.frameskip(), kFrameskip);
    EXPECT_EQ(d.action_dim(), kActionDim);
    EXPECT_EQ(d.proprio_dim(), kProprioDim);
    ASSERT_EQ(d.action_low_size(), 2);
    EXPECT_FLOAT_EQ(d.action_low(0), -1.0f);
    EXPECT_FLOAT_EQ(d.action_high(1), 1.0f);
    EXPECT_NE(d.source().find("arm"), std::string::npos);
  }
  ASSERT_TRUE(
      io::WriteModelBundle(*io::MakeRandomModelBundle(io::SmallConfig(), 22), repo_->File("arm/2")).ok());
  {
    grpc::ClientContext context;
    SetTimeout(context, 30000);
    v1::LoadModelRequest request;
    request.set_name("arm");
    v1::ModelDescription d;
    const grpc::Status st = models_->Load(&context, request, &d);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_EQ(d.version(), "2");
  }
  {
    // The new version serves requests that name no version.
    v1::RankRequest request = MakeRankRequest(2, 1);
    request.mutable_model()->set_name("arm");
    grpc::ClientContext context;
    SetTimeout(context, 20000);
    v1::RankResponse response;
    ASSERT_TRUE(planner_->Rank(&context, request, &response).ok());
    EXPECT_EQ(response.model_version(), "2");
  }
  {
    grpc::ClientContext context;
    SetTimeout(context, 5000);
    v1::UnloadModelRequest request;
    request.mutable_model()->set_name("arm");
    request.mutable_model()->set_version("2");
    v1::UnloadModelResponse response;
    ASSERT_TRUE(models_->Unload(&context, request, &response).ok());
  }
  {
    v1::ModelDescription d;
    ASSERT_TRUE(DescribeArm(&d).ok());
    EXPECT_EQ(d.version(), "1");  // back to the remaining version
  }
  {
    grpc::ClientContext context;
    SetTimeout(context, 5000);
    v1::DescribeModelRequest request;
    request.mutable_model()->set_name("no-such-model");
    v1::ModelDescription d;
    const grpc::Status st = models_->Describe(&context, request, &d);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_NE(st.error_message().find("no-such-model"), std::string::npos);
  }
}

TEST_F(RpcTest, HealthCheck) {
  EXPECT_EQ(HealthCheck(channel_), "SERVING");
  EXPECT_EQ(HealthCheck(channel_, "sparseplan.v1.Planner"), "SERVING");
  EXPECT_EQ(HealthCheck(channel_, "no.such.Service"),
            "rpc error " + std::to_string(grpc::StatusCode::NOT_FOUND));
}

TEST_F(RpcTest, ReflectionListsServicesAndDescribesPlanner) {
  auto stub = refl::ServerReflection::NewStub(channel_);
  grpc::ClientContext context;
  SetTimeout(context, 10000);
  auto stream = stub->ServerReflectionInfo(&context);
  refl::ServerReflectionRequest list;
  list.set_list_services("");
  ASSERT_TRUE(stream->Write(list));
  refl::ServerReflectionResponse response;
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_list_services_response());
  std::set<std::string> services;
  for (const auto& s : response.list_services_response().service()) services.insert(s.name());
  EXPECT_TRUE(services.count("sparseplan.v1.Planner"));
  EXPECT_TRUE(services.count("sparseplan.v1.Models"));
  EXPECT_TRUE(services.count("grpc.health.v1.Health"));

  refl::ServerReflectionRequest symbol;
  symbol.set_file_containing_symbol("sparseplan.v1.Planner");
  ASSERT_TRUE(stream->Write(symbol));
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_file_descriptor_response());
  std::set<std::string> methods;
  for (const std::string& bytes : response.file_descriptor_response().file_descriptor_proto()) {
    google::protobuf::FileDescriptorProto file;
    ASSERT_TRUE(file.ParseFromString(bytes));
    for (const auto& service : file.service()) {
      if (service.name() != "Planner") continue;
      for (const auto& m : service.method()) methods.insert(m.name());
    }
  }
  EXPECT_EQ(methods, (std::set<std::string>{"Rank", "Plan", "Stream"}));
  ASSERT_TRUE(stream->WritesDone());
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(RpcTest, LogsOneJsonLinePerRpc) {
  v1::ListModelsResponse list;
  grpc::ClientContext context;
  SetTimeout(context, 5000);
  ASSERT_TRUE(models_->List(&context, {}, &list).ok());
  // Log lines are written before the response; poll briefly anyway.
  std::vector<std::string> lines;
  for (int i = 0; i < 50 && lines.empty(); ++i) {
    lines = server_->LogLines({"\"method\":\"Models.List\"", "\"code\":\"OK\""});
    if (lines.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_FALSE(lines.empty()) << server_->Log();
}

}  // namespace
}  // namespace sparseplan::testing
