// Every RPC of the server once, against the real binary: Planner.Rank / Plan / Stream, Models.*,
// grpc.health.v1.Health/Check and v1alpha server reflection.
#include <algorithm>
#include <fstream>
#include <functional>
#include <set>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "core/model/world_model.h"
#include "core/plan/ranking.h"
#include "google/protobuf/descriptor.pb.h"
#include "grpc/reflection/v1alpha/reflection.grpc.pb.h"
#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

namespace refl = grpc::reflection::v1alpha;

class RpcTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    repo_ = new TempDir();
    // One model in the repository ("arm" version 1) and a second version to load at run time.
    ASSERT_TRUE(io::WriteModelBundle(*io::MakeRandomModelBundle(io::SmallConfig(), 21), repo_->File("arm/1")).ok());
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

  static TempDir* repo_;
  static ServerProcess* server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Planner::Stub> planner_;
  std::unique_ptr<v1::Models::Stub> models_;
};
TempDir* RpcTest::repo_ = nullptr;
ServerProcess* RpcTest::server_ = nullptr;

TEST_F(RpcTest, RankOrdersCandidatesAndReturnsTheBest) {
  const v1::RankRequest request = MakeRankRequest(/*K=*/6, /*H=*/2);
  grpc::ClientContext context;
  SetTimeout(context, 20000);
  v1::RankResponse response;
  const grpc::Status st = planner_->Rank(&context, request, &response);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(response.ranked_size(), 6);
  std::set<int> indices;
  for (int i = 0; i < 6; ++i) {
    indices.insert(response.ranked(i).index());
    if (i > 0) {
      EXPECT_LE(response.ranked(i - 1).cost(), response.ranked(i).cost());
    }
  }
  EXPECT_EQ(indices.size(), 6u);
  EXPECT_EQ(*indices.begin(), 0);
  EXPECT_EQ(*indices.rbegin(), 5);
  const v1::ActionChunk& best = response.best();
  EXPECT_EQ(best.candidate_index(), response.ranked(0).index());
  EXPECT_FLOAT_EQ(best.cost(), response.ranked(0).cost());
  EXPECT_EQ(best.start_timestep(), request.history().observations(kNumHist - 1).timestep());
  ASSERT_EQ(best.actions().shape_size(), 2);
  EXPECT_EQ(best.actions().shape(0), 2 * kFrameskip);
  EXPECT_EQ(best.actions().shape(1), kActionDim);
  // The best chunk is the winning candidate itself, unchanged.
  const int rows = 2 * kFrameskip * kActionDim;
  ASSERT_EQ(best.actions().values_size(), rows);
  for (int i = 0; i < rows; ++i) {
    EXPECT_EQ(best.actions().values(i), request.candidates().values(best.candidate_index() * rows + i));
  }
  EXPECT_EQ(response.model_version(), "1");
  EXPECT_EQ(response.imagination().tokens_total(), 64);
  EXPECT_EQ(response.imagination().tokens_kept(), 32);  // the default drop ratio 0.5
  EXPECT_FLOAT_EQ(response.imagination().drop_ratio(), 0.5f);
  EXPECT_EQ(response.imagination().selector(), "random");
  EXPECT_GT(response.timings().total_ms(), 0);
}

TEST_F(RpcTest, RankAcceptsJpegAndPngAndFullSelector) {
  v1::RankRequest request = MakeRankRequest(4, 1);
  std::vector<uint8_t> jpeg;
  {
    const v1::Image png = PngImage(3, 96, 80);  // resized to 64 by the server
    cv::Mat bgr = cv::imdecode(std::vector<uint8_t>(png.encoded().begin(), png.encoded().end()), cv::IMREAD_COLOR);
    cv::imencode(".jpg", bgr, jpeg);
  }
  request.mutable_history()->mutable_observations(0)->mutable_image()->set_encoded(std::string(jpeg.begin(), jpeg.end()));
  *request.mutable_history()->mutable_observations(1)->mutable_image() = PngImage(4, 32, 32);  // upscaled
  request.mutable_settings()->set_selector("full");
  grpc::ClientContext context;
  SetTimeout(context, 20000);
  v1::RankResponse response;
  const grpc::Status st = planner_->Rank(&context, request, &response);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(response.imagination().tokens_kept(), 64);
  EXPECT_EQ(response.imagination().selector(), "full");
}

TEST_F(RpcTest, PlanReturnsAChunkWithinBoundsAndIsDeterministic) {
  v1::PlanRequest request = MakePlanRequest(/*samples=*/16, /*iterations=*/3, /*horizon=*/2);
  request.mutable_settings()->mutable_cem()->set_execute_steps(1);
  v1::PlanResponse first, second;
  for (v1::PlanResponse* response : {&first, &second}) {
    grpc::ClientContext context;
    SetTimeout(context, 30000);
    const grpc::Status st = planner_->Plan(&context, request, response);
    ASSERT_TRUE(st.ok()) << st.error_message();
  }
  const v1::ActionChunk& chunk = first.chunk();
  EXPECT_EQ(chunk.candidate_index(), -1);
  EXPECT_EQ(chunk.start_timestep(), 2 * kFrameskip);
  ASSERT_EQ(chunk.actions().shape_size(), 2);
  EXPECT_EQ(chunk.actions().shape(0), kFrameskip);  // execute_steps 1
  EXPECT_EQ(chunk.actions().shape(1), kActionDim);
  ASSERT_EQ(chunk.actions().values_size(), kFrameskip * kActionDim);
  for (float v : chunk.actions().values()) {
    EXPECT_GE(v, -1.0f);
    EXPECT_LE(v, 1.0f);
  }
  ASSERT_EQ(first.iteration_best_costs_size(), 3);
  EXPECT_FLOAT_EQ(chunk.cost(), first.iteration_best_costs(2));
  EXPECT_EQ(first.imagination().predictor_calls(), 3 * 2);
  // Seeded: the same request gives the same plan.
  ASSERT_EQ(second.chunk().actions().values_size(), chunk.actions().values_size());
  for (int i = 0; i < chunk.actions().values_size(); ++i) {
    EXPECT_EQ(second.chunk().actions().values(i), chunk.actions().values(i));
  }
}

TEST_F(RpcTest, StreamOpensAndAnswersEachObservation) {
  grpc::ClientContext context;
  SetTimeout(context, 30000);
  auto stream = planner_->Stream(&context);
  v1::StreamRequest open;
  *open.mutable_open() = MakeOpenSession("rpc-test-robot");
  open.mutable_open()->set_chunk_size(7);
  ASSERT_TRUE(stream->Write(open));
  v1::StreamResponse response;
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_opened());
  EXPECT_EQ(response.opened().session_id(), "rpc-test-robot");
  EXPECT_EQ(response.opened().model_version(), "1");
  EXPECT_EQ(response.opened().num_hist(), kNumHist);
  EXPECT_EQ(response.opened().frameskip(), kFrameskip);
  EXPECT_EQ(response.opened().action_dim(), kActionDim);
  EXPECT_EQ(response.opened().proprio_dim(), kProprioDim);
  EXPECT_EQ(response.opened().image_size(), kImageSize);

  for (int64_t t : {0, 5, 10, 13}) {
    ASSERT_TRUE(stream->Write(MakeStreamObservation(t, t == 0 ? 0 : (t == 13 ? 3 : 5), static_cast<int>(t))));
    ASSERT_TRUE(stream->Read(&response)) << "t=" << t;
    ASSERT_TRUE(response.has_chunk());
    EXPECT_EQ(response.chunk().observation_timestep(), t);
    EXPECT_EQ(response.chunk().chunk().start_timestep(), t);
    ASSERT_EQ(response.chunk().chunk().actions().shape_size(), 2);
    EXPECT_EQ(response.chunk().chunk().actions().shape(0), 7);
    EXPECT_EQ(response.chunk().chunk().candidate_index(), -1);
  }
  // An observation with candidates is ranked instead of planned.
  v1::StreamRequest ranked = MakeStreamObservation(15, 2, 15);
  *ranked.mutable_observation()->mutable_candidates() = MakeCandidates(3, 2, 9);
  ASSERT_TRUE(stream->Write(ranked));
  ASSERT_TRUE(stream->Read(&response));
  EXPECT_GE(response.chunk().chunk().candidate_index(), 0);
  EXPECT_LT(response.chunk().chunk().candidate_index(), 3);
  EXPECT_EQ(response.chunk().chunk().actions().shape(0), 7);
  ASSERT_TRUE(stream->WritesDone());
  EXPECT_FALSE(stream->Read(&response));
  const grpc::Status st = stream->Finish();
  EXPECT_TRUE(st.ok()) << st.error_message();
}

// The arrival signal: the model's cost between the observed frame and the goal (0 for the goal's own image
// and proprio), and the threshold from the model folder's stop.json in SessionOpened.
TEST_F(RpcTest, StreamReportsTheObservedCostAndTheModelsStopThreshold) {
  grpc::ClientContext context;
  SetTimeout(context, 30000);
  auto stream = planner_->Stream(&context);
  v1::StreamRequest open;
  *open.mutable_open() = MakeOpenSession("rpc-observed-cost");
  open.mutable_open()->mutable_model()->set_name("arm");
  open.mutable_open()->mutable_model()->set_version("1");
  ASSERT_TRUE(stream->Write(open));
  v1::StreamResponse response;
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_opened());
  EXPECT_FLOAT_EQ(response.opened().stop_cost(), 0.25f);
  ASSERT_TRUE(stream->Write(MakeStreamObservation(0, 0, 3)));  // another image and proprio than the goal's
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.chunk().has_observed_cost());
  const float away = response.chunk().observed_cost();
  EXPECT_GT(away, 1e-4f);
  v1::StreamRequest at_goal = MakeStreamObservation(5, 5, 99);  // the goal's pixels (PNG there, raw here)
  ASSERT_TRUE(stream->Write(at_goal));
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.chunk().has_observed_cost());
  EXPECT_LT(response.chunk().observed_cost(), 1e-6f) << "away " << away;
  ASSERT_TRUE(stream->WritesDone());
  EXPECT_FALSE(stream->Read(&response));
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(RpcTest, ModelWithAnUnusableStopFileIsNotLoaded) {
  ASSERT_TRUE(io::WriteModelBundle(*io::MakeRandomModelBundle(io::SmallConfig(), 23), repo_->File("badstop/1")).ok());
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

TEST_F(RpcTest, StreamObservationBudgetsChooseDropRatioAndIterations) {
  grpc::ClientContext context;
  SetTimeout(context, 60000);
  auto stream = planner_->Stream(&context);
  v1::StreamRequest open;
  *open.mutable_open() = MakeOpenSession("budget-robot");
  open.mutable_open()->mutable_settings()->set_drop_ratio(0.2f);  // the session's choice
  open.mutable_open()->mutable_settings()->mutable_cem()->set_iterations(6);
  ASSERT_TRUE(stream->Write(open));
  v1::StreamResponse response;
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_opened());
  // No budget: the session's drop ratio and all iterations.
  ASSERT_TRUE(stream->Write(MakeStreamObservation(0, 0, 0)));
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_chunk());
  EXPECT_FALSE(response.chunk().imagination().chosen_by_budget());
  EXPECT_NEAR(response.chunk().imagination().drop_ratio(), 0.2f, 0.05f);
  EXPECT_EQ(response.chunk().imagination().cem_iterations(), 6);
  // An hour: every token and every iteration fit.
  v1::StreamRequest generous = MakeStreamObservation(5, 5, 5);
  generous.mutable_observation()->set_latency_budget_ms(3.6e6);
  ASSERT_TRUE(stream->Write(generous));
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_chunk());
  EXPECT_TRUE(response.chunk().imagination().chosen_by_budget());
  EXPECT_EQ(response.chunk().imagination().drop_ratio(), 0.0f);
  EXPECT_EQ(response.chunk().imagination().cem_iterations(), 6);
  // A microsecond: nothing fits, so imagination degrades (sparsest ratio, one iteration) instead of failing.
  v1::StreamRequest tight = MakeStreamObservation(10, 5, 10);
  tight.mutable_observation()->set_latency_budget_ms(0.001);
  ASSERT_TRUE(stream->Write(tight));
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_chunk());
  EXPECT_TRUE(response.chunk().imagination().chosen_by_budget());
  EXPECT_GE(response.chunk().imagination().drop_ratio(), 0.85f);
  EXPECT_EQ(response.chunk().imagination().cem_iterations(), 1);
  ASSERT_TRUE(stream->WritesDone());
  EXPECT_FALSE(stream->Read(&response));
  const grpc::Status st = stream->Finish();
  EXPECT_TRUE(st.ok()) << st.error_message();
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
    grpc::ClientContext context;
    SetTimeout(context, 5000);
    v1::DescribeModelRequest request;
    request.mutable_model()->set_name("arm");
    v1::ModelDescription d;
    ASSERT_TRUE(models_->Describe(&context, request, &d).ok());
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
  ASSERT_TRUE(io::WriteModelBundle(*io::MakeRandomModelBundle(io::SmallConfig(), 22), repo_->File("arm/2")).ok());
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
    grpc::ClientContext context;
    SetTimeout(context, 5000);
    v1::DescribeModelRequest request;
    request.mutable_model()->set_name("arm");
    v1::ModelDescription d;
    ASSERT_TRUE(models_->Describe(&context, request, &d).ok());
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
  EXPECT_EQ(HealthCheck(channel_, "no.such.Service"), "rpc error " + std::to_string(grpc::StatusCode::NOT_FOUND));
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

// A CLS-token baseline model (predictor.visual_tokens "cls", docs/BUNDLE.md) served from a repository,
// calibrated at load: Rank, Plan and Stream work on it, and drop ratios and latency budgets are clamped
// to its one token with an honest report (drop ratio 0, 1 of 1 token, selector "full").
class ClsModelRpcTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    repo_ = new TempDir();
    io::ModelConfig c = io::SmallConfig();
    c.name = "small-cls";
    c.predictor.visual_tokens = io::VisualTokens::kCls;
    ASSERT_TRUE(io::WriteModelBundle(*io::MakeRandomModelBundle(c, 31), repo_->File("cls/1")).ok());
    auto server = ServerProcess::Start(
        {.args = {"--threads", "2", "--model-repository", repo_->path()}, .calibrate = true});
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
    planner_ = v1::Planner::NewStub(Connect(server_->address()));
  }

  static v1::RankRequest ClsRank(int K, int H) {
    v1::RankRequest r = MakeRankRequest(K, H);
    r.mutable_model()->set_name("cls");
    return r;
  }

  v1::RankResponse Rank(const v1::RankRequest& request) {
    grpc::ClientContext context;
    SetTimeout(context, 30000);
    v1::RankResponse response;
    const grpc::Status st = planner_->Rank(&context, request, &response);
    EXPECT_TRUE(st.ok()) << st.error_message();
    return response;
  }

  static void ExpectOneTokenReport(const v1::ImaginationReport& r, const std::string& what) {
    EXPECT_EQ(r.drop_ratio(), 0.0f) << what;
    EXPECT_EQ(r.tokens_kept(), 1) << what;
    EXPECT_EQ(r.tokens_total(), 1) << what;
    EXPECT_EQ(r.selector(), "full") << what;
    EXPECT_FALSE(r.chosen_by_budget()) << what;
  }

  static TempDir* repo_;
  static ServerProcess* server_;
  std::unique_ptr<v1::Planner::Stub> planner_;
};
TempDir* ClsModelRpcTest::repo_ = nullptr;
ServerProcess* ClsModelRpcTest::server_ = nullptr;

TEST_F(ClsModelRpcTest, RankCostsEqualTheEngineOnTheClsTokens) {
  const int K = 5, H = 2;
  v1::RankRequest request = ClsRank(K, H);
  request.mutable_settings()->set_drop_ratio(0.0f);
  const v1::RankResponse response = Rank(request);
  ASSERT_EQ(response.ranked_size(), K);
  ExpectOneTokenReport(response.imagination(), "drop_ratio 0");

  // The same computation in process: encode the raw history frames and the goal (its PNG is lossless), run
  // on the CLS tokens. Actions, candidates and proprio have mean 0 / std 1, so normalized = raw.
  auto model = WorldModel::Load(repo_->File("cls/1"));
  ASSERT_TRUE(model.ok()) << model.status();
  ASSERT_TRUE((*model)->cls_tokens());
  const v1::Image goal_raw = RawImage(99);
  std::vector<ImageView> views;
  for (int i = 0; i < kNumHist; ++i) {
    const v1::RawImage& raw = request.history().observations(i).image().raw();
    views.push_back({reinterpret_cast<const uint8_t*>(raw.data().data()), kImageSize, kImageSize, 3, 0});
  }
  views.push_back({reinterpret_cast<const uint8_t*>(goal_raw.raw().data().data()), kImageSize, kImageSize, 3, 0});
  ComputePool pool(1);
  EncoderOutput enc;
  ASSERT_TRUE((*model)->encoder().Encode(views, pool, &enc).ok());
  const int E = (*model)->visual_width();
  std::vector<float> proprio;
  for (int i = 0; i < kNumHist; ++i)
    for (float v : request.history().observations(i).proprio()) proprio.push_back(v);
  const std::vector<float> goal_proprio(request.goal().proprio().begin(), request.goal().proprio().end());
  const std::vector<float> actions(request.history().executed_actions().values().begin(),
                                   request.history().executed_actions().values().end());
  const std::vector<float> candidates(request.candidates().values().begin(), request.candidates().values().end());
  const std::vector<int32_t> subset = {0};
  RolloutContext ctx;
  ctx.history_frames = kNumHist;
  ctx.history_visual = enc.cls.data();  // (F0, 1, E): the CLS rows of the three history frames
  ctx.history_proprio = proprio.data();
  ctx.history_actions = actions.data();
  ctx.goal_visual = enc.cls.data() + static_cast<size_t>(kNumHist) * E;
  ctx.goal_proprio = goal_proprio.data();
  ctx.subset = subset;
  RolloutScratch scratch;
  auto expected = RankCandidates(**model, ctx, K, H, candidates.data(), scratch, pool);
  ASSERT_TRUE(expected.ok()) << expected.status();
  for (int i = 0; i < K; ++i) {
    const int k = response.ranked(i).index();
    EXPECT_EQ(k, expected->order[i]) << "rank " << i;
    EXPECT_NEAR(response.ranked(i).cost(), expected->costs[k], 1e-5 * std::max(1.0f, expected->costs[k])) << k;
  }
}

TEST_F(ClsModelRpcTest, DropRatiosAndBudgetsAreClampedToTheOneToken) {
  const v1::RankResponse full = [&] {
    v1::RankRequest r = ClsRank(6, 2);
    r.mutable_settings()->set_drop_ratio(0.0f);
    return Rank(r);
  }();
  ASSERT_EQ(full.ranked_size(), 6);
  struct Case {
    const char* what;
    std::function<void(v1::PlanningSettings*)> set;
  };
  const std::vector<Case> cases = {
      {"default drop ratio (0.5)", [](v1::PlanningSettings*) {}},
      {"drop_ratio 0.9", [](v1::PlanningSettings* s) { s->set_drop_ratio(0.9f); }},
      {"latency budget", [](v1::PlanningSettings* s) { s->set_latency_budget_ms(0.001); }},
      {"attention selector", [](v1::PlanningSettings* s) { s->set_selector("attention"); s->set_drop_ratio(0.5f); }},
      {"lhs selector", [](v1::PlanningSettings* s) { s->set_selector("lhs"); s->set_drop_ratio(0.3f); }},
  };
  for (const Case& c : cases) {
    v1::RankRequest r = ClsRank(6, 2);
    c.set(r.mutable_settings());
    const v1::RankResponse response = Rank(r);
    ASSERT_EQ(response.ranked_size(), 6) << c.what;
    ExpectOneTokenReport(response.imagination(), c.what);
    // Clamped, not approximated: exactly the full computation.
    for (int i = 0; i < 6; ++i) {
      EXPECT_EQ(response.ranked(i).index(), full.ranked(i).index()) << c.what;
      EXPECT_EQ(response.ranked(i).cost(), full.ranked(i).cost()) << c.what;
    }
  }
  // Out-of-range values are still rejected by the settings validation, naming the field.
  v1::RankRequest bad = ClsRank(2, 1);
  bad.mutable_settings()->set_drop_ratio(1.0f);
  grpc::ClientContext context;
  SetTimeout(context, 10000);
  v1::RankResponse response;
  const grpc::Status st = planner_->Rank(&context, bad, &response);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("settings.drop_ratio"), std::string::npos) << st.error_message();
}

TEST_F(ClsModelRpcTest, PlanAndStreamWorkOnAClsModel) {
  v1::PlanRequest plan = MakePlanRequest(/*samples=*/16, /*iterations=*/2, /*horizon=*/2);
  plan.mutable_model()->set_name("cls");
  plan.mutable_settings()->set_drop_ratio(0.5f);
  {
    grpc::ClientContext context;
    SetTimeout(context, 30000);
    v1::PlanResponse response;
    const grpc::Status st = planner_->Plan(&context, plan, &response);
    ASSERT_TRUE(st.ok()) << st.error_message();
    ExpectOneTokenReport(response.imagination(), "plan");
    EXPECT_EQ(response.iteration_best_costs_size(), 2);
    EXPECT_EQ(response.chunk().actions().values_size(), 2 * kFrameskip * kActionDim);
  }
  grpc::ClientContext context;
  SetTimeout(context, 30000);
  auto stream = planner_->Stream(&context);
  v1::StreamRequest open;
  *open.mutable_open() = MakeOpenSession("cls-robot");
  open.mutable_open()->mutable_model()->set_name("cls");
  open.mutable_open()->mutable_settings()->set_latency_budget_ms(50);
  ASSERT_TRUE(stream->Write(open));
  v1::StreamResponse response;
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_opened());
  for (int64_t t : {0, 5}) {
    ASSERT_TRUE(stream->Write(MakeStreamObservation(t, t == 0 ? 0 : 5, static_cast<int>(t))));
    ASSERT_TRUE(stream->Read(&response)) << "t=" << t;
    ASSERT_TRUE(response.has_chunk()) << "t=" << t;
    ExpectOneTokenReport(response.chunk().imagination(), "stream");
  }
  ASSERT_TRUE(stream->WritesDone());
  EXPECT_FALSE(stream->Read(&response));
  const grpc::Status st = stream->Finish();
  EXPECT_TRUE(st.ok()) << st.error_message();
}

}  // namespace
}  // namespace sparseplan::testing
