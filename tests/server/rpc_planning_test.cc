// Planner.Rank and Planner.Plan against the real binary: ranking order and the best chunk, image encodings
// and selectors, a CEM plan within the action bounds that is the same for the same request.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <set>
#include <string>
#include <vector>

#include "tests/server/request_builders.h"
#include "tests/server/rpc_fixture.h"

namespace sparseplan::testing {
namespace {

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
    cv::Mat bgr =
        cv::imdecode(std::vector<uint8_t>(png.encoded().begin(), png.encoded().end()), cv::IMREAD_COLOR);
    cv::imencode(".jpg", bgr, jpeg);
  }
  request.mutable_history()->mutable_observations(0)->mutable_image()->set_encoded(
      std::string(jpeg.begin(), jpeg.end()));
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

}  // namespace
}  // namespace sparseplan::testing
