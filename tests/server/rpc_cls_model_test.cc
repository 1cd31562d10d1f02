// Planner.Rank / Plan / Stream against the real binary serving a CLS-token baseline model: costs equal
// the engine's in process, and drop ratios and latency budgets are clamped to the one token.
#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <string>
#include <vector>

#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "core/model/world_model.h"
#include "core/plan/ranking.h"
#include "tests/server/request_builders.h"
#include "tests/server/rpc_fixture.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

// A CLS-token baseline model (predictor.visual_tokens "cls", docs/BUNDLE.md) served from a repository,
// calibrated at load: Rank, Plan and Stream work on it, and drop ratios and latency budgets are clamped
// to its one token with an honest report (drop ratio 0, 1 of 1 token, selector "full").
class ClsModelRpcTest : public RepositoryServerTest {
 protected:
  static void SetUpTestSuite() {
    StartServer(
        [](TempDir& repo) {
          io::ModelConfig c = io::SmallConfig();
          c.name = "small-cls";
          c.predictor.visual_tokens = io::VisualTokens::kCls;
          ASSERT_TRUE(io::WriteModelBundle(*io::MakeRandomModelBundle(c, 31), repo.File("cls/1")).ok());
        },
        /*calibrate=*/true);
  }
  static void TearDownTestSuite() { StopServer(); }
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

  std::unique_ptr<v1::Planner::Stub> planner_;
};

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
  views.push_back(
      {reinterpret_cast<const uint8_t*>(goal_raw.raw().data().data()), kImageSize, kImageSize, 3, 0});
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
  const std::vector<float> candidates(request.candidates().values().begin(),
                                      request.candidates().values().end());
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
    EXPECT_NEAR(response.ranked(i).cost(), expected->costs[k], 1e-5 * std::max(1.0f, expected->costs[k]))
        << k;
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
      {"attention selector",
       [](v1::PlanningSettings* s) {
         s->set_selector("attention");
         s->set_drop_ratio(0.5f);
       }},
      {"lhs selector",
       [](v1::PlanningSettings* s) {
         s->set_selector("lhs");
         s->set_drop_ratio(0.3f);
       }},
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
  EndStream(*stream);
}

}  // namespace
}  // namespace sparseplan::testing
