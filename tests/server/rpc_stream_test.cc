// Planner.Stream against the real binary: a session opens and answers each observation (planned or
// ranked), reports the observed cost and the model's stop threshold, and fits latency budgets.
#include <gtest/gtest.h>

#include "tests/server/request_builders.h"
#include "tests/server/rpc_fixture.h"

namespace sparseplan::testing {
namespace {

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
  EndStream(*stream);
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
  EndStream(*stream);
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
  EndStream(*stream);
}

}  // namespace
}  // namespace sparseplan::testing
