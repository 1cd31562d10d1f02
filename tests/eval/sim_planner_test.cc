// The diagnostic planners on a case with a known optimum: in the U-maze's top corridor the goal one cell
// away is reachable within one horizon, so the best terminal distance is ~0. sim-state must find it, and
// because it imagines in an exact copy of the simulator its predicted cost must equal the outcome of
// executing its plan; sim-latent's predicted cost must equal the model's objective on the frame the plan
// really reaches. Uses the embedded PointMaze model for the action normalization and the encoder.
#include "bench/eval/sim_planner.h"

#include <cmath>
#include <memory>
#include <vector>

#include "bench/eval/model_planner.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"
#include "gtest/gtest.h"
#include "sim/env_registry.h"

namespace sparseplan::eval {
namespace {

class SimPlannerTest : public testing::Test {
 protected:
  void SetUp() override {
    auto m = WorldModel::Load(std::string(SPARSEPLAN_SOURCE_DIR) + "/models/pointmaze");
    ASSERT_TRUE(m.ok()) << m.status();
    model_ = *std::move(m);
    options_.image_size = model_->config().encoder.image_size;
    options_.render = false;
    env_ = MakeEnv();
    ASSERT_TRUE(env_->Reset(1).ok());
    ASSERT_TRUE(env_->SetState(start_).ok());
    goal_.state = goal_state_;
    goal_.rgb.resize(static_cast<size_t>(options_.image_size) * options_.image_size * 3);
    ASSERT_TRUE(env_->SetState(goal_state_).ok());
    ASSERT_TRUE(env_->Render(goal_.rgb).ok());
    goal_.proprio = env_->Proprio();
    ASSERT_TRUE(env_->SetState(start_).ok());
  }

  std::unique_ptr<sim::Env> MakeEnv() const {
    auto env = sim::MakeEnv("pointmaze", options_);
    EXPECT_TRUE(env.ok()) << env.status();
    return *std::move(env);
  }

  // Executes `actions` from `from` (default: the start state); returns the env there.
  std::unique_ptr<sim::Env> Execute(const std::vector<double>& actions, std::vector<double> from = {}) const {
    auto env = MakeEnv();
    EXPECT_TRUE(env->Reset(1).ok());
    EXPECT_TRUE(env->SetState(from.empty() ? start_ : from).ok());
    for (size_t i = 0; i + 1 < actions.size(); i += 2) {
      EXPECT_TRUE(env->Step(std::vector<double>{actions[i], actions[i + 1]}).ok());
    }
    return env;
  }

  SimPlannerOptions Options(SimCost cost) const {
    SimPlannerOptions o;
    o.cost = cost;
    o.cem = {5, 100, 10, 10, 1.0f, 3};
    return o;
  }

  std::unique_ptr<WorldModel> model_;
  sim::EnvOptions options_;
  std::unique_ptr<sim::Env> env_;
  const std::vector<double> start_ = {1.0, 1.0, 0.0, 0.0};
  const std::vector<double> goal_state_ = {1.0, 2.0, 0.0, 0.0};  // one cell along the open top corridor
  EpisodeGoal goal_;
  ComputePool pool_{1};
};

TEST_F(SimPlannerTest, StateCostFindsTheKnownOptimumAndPredictsItsOutcomeExactly) {
  SimPlanner planner(*model_, MakeEnv(), Options(SimCost::kState), pool_);
  ASSERT_TRUE(planner.StartEpisode(1, goal_).ok());
  auto plan = planner.Plan({}, start_);
  ASSERT_TRUE(plan.ok()) << plan.status();
  ASSERT_EQ(plan->actions.size(), 5u * 5u * 2u);
  for (double a : plan->actions) {
    EXPECT_GE(a, -1.0);
    EXPECT_LE(a, 1.0);
  }
  EXPECT_LT(plan->predicted_cost, 0.1);  // the optimum is ~0; a 1-unit straight move fits in 25 actions
  auto reached = Execute(plan->actions);
  EXPECT_LT(reached->DistanceToGoal(goal_state_), 0.1);
  EXPECT_TRUE(reached->IsSuccess(goal_state_));
}

TEST_F(SimPlannerTest, StateCostImaginesExactlyWhatTheSimulatorDoes) {
  // Two samples, one elite, one iteration: the plan is the elite itself, so its predicted cost must be
  // exactly the distance that executing it gives.
  SimPlannerOptions o = Options(SimCost::kState);
  o.cem = {5, 2, 1, 1, 1.0f, 3};
  SimPlanner planner(*model_, MakeEnv(), o, pool_);
  ASSERT_TRUE(planner.StartEpisode(1, goal_).ok());
  std::vector<double> moving = {1.0, 1.0, 0.8, 0.5};  // a moving start: zero actions still go somewhere
  auto plan = planner.Plan({}, moving);
  ASSERT_TRUE(plan.ok()) << plan.status();
  auto env = Execute(plan->actions, moving);
  EXPECT_FLOAT_EQ(static_cast<float>(env->DistanceToGoal(goal_state_)), static_cast<float>(plan->predicted_cost));
  EXPECT_GT(plan->predicted_cost, 0.0);
}

TEST_F(SimPlannerTest, LatentCostReachesTheGoalAndMatchesTheModelObjective) {
  SimPlanner planner(*model_, MakeEnv(), Options(SimCost::kLatent), pool_);
  ASSERT_TRUE(planner.StartEpisode(1, goal_).ok());
  auto plan = planner.Plan({}, start_);
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->kept_tokens, model_->num_patches());
  auto reached = Execute(plan->actions);
  EXPECT_TRUE(reached->IsSuccess(goal_state_)) << "distance " << reached->DistanceToGoal(goal_state_);
  // Far from the goal frame, near it: the model's objective on the frame the plan really reaches.
  ObservedFrame final_frame, goal_frame;
  final_frame.rgb.resize(goal_.rgb.size());
  ASSERT_TRUE(reached->Render(final_frame.rgb).ok());
  final_frame.proprio = reached->Proprio();
  goal_frame.rgb = goal_.rgb;
  goal_frame.proprio = goal_.proprio;
  // Visual cost only (alpha 0): the proprio term also compares velocities, and the goal is at rest.
  auto scorer = ModelPlanner::Create(*model_, MpcOptions{}, 0.0f, pool_);
  ASSERT_TRUE(scorer.ok());
  auto cost = (*scorer)->FrameCost(final_frame, goal_frame);
  ASSERT_TRUE(cost.ok()) << cost.status();
  // A far-away frame (the start) costs more than the plan's outcome.
  ObservedFrame start_frame;
  start_frame.rgb.resize(goal_.rgb.size());
  ASSERT_TRUE(env_->Render(start_frame.rgb).ok());
  start_frame.proprio = env_->Proprio();
  auto start_cost = (*scorer)->FrameCost(start_frame, goal_frame);
  ASSERT_TRUE(start_cost.ok());
  EXPECT_GT(*start_cost, *cost);
}

TEST_F(SimPlannerTest, LatentCostIsTheModelObjectiveOfTheFrameReached) {
  // One elite: the plan is that candidate, so its predicted cost is the objective of the frame it reaches.
  SimPlannerOptions o = Options(SimCost::kLatent);
  o.cem = {5, 2, 1, 1, 1.0f, 3};
  SimPlanner planner(*model_, MakeEnv(), o, pool_);
  ASSERT_TRUE(planner.StartEpisode(1, goal_).ok());
  std::vector<double> moving = {1.0, 1.0, 0.8, 0.5};
  auto plan = planner.Plan({}, moving);
  ASSERT_TRUE(plan.ok()) << plan.status();
  auto env = Execute(plan->actions, moving);
  ObservedFrame reached, goal_frame;
  reached.rgb.resize(goal_.rgb.size());
  ASSERT_TRUE(env->Render(reached.rgb).ok());
  reached.proprio = env->Proprio();
  goal_frame.rgb = goal_.rgb;
  goal_frame.proprio = goal_.proprio;
  auto scorer = ModelPlanner::Create(*model_, MpcOptions{}, -1.0f, pool_);
  ASSERT_TRUE(scorer.ok());
  auto cost = (*scorer)->FrameCost(reached, goal_frame);
  ASSERT_TRUE(cost.ok()) << cost.status();
  EXPECT_NEAR(plan->predicted_cost, *cost, 1e-5 * *cost);
}

TEST_F(SimPlannerTest, PlanBeforeStartEpisodeIsAnError) {
  SimPlanner planner(*model_, MakeEnv(), Options(SimCost::kState), pool_);
  EXPECT_FALSE(planner.Plan({}, start_).ok());
}

}  // namespace
}  // namespace sparseplan::eval
