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
#include "bench/eval/objective.h"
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
  SimPlannerOptions o = Options(SimCost::kState);
  o.cem.iterations = 20;  // CEM converges on the optimum; at the paper's 10 the mean still ends 0.13 away
  SimPlanner planner(*model_, MakeEnv(), o, pool_);
  ASSERT_TRUE(planner.StartEpisode(1, goal_).ok());
  auto plan = planner.Plan({}, start_, {});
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

// Real-time chunking: 8 queued actions that push away from the goal are the plan's first rows, and the
// rest of the plan, optimized given them, still brings the ball to the goal.
TEST_F(SimPlannerTest, QueuedActionsAreThePlansFirstRowsAndTheRestPlansFromThem) {
  SimPlannerOptions o = Options(SimCost::kState);
  o.cem.iterations = 20;
  SimPlanner planner(*model_, MakeEnv(), o, pool_);
  ASSERT_TRUE(planner.StartEpisode(1, goal_).ok());
  std::vector<double> queued;
  for (int i = 0; i < 8; ++i) queued.insert(queued.end(), {0.0, -0.6});  // away from the goal at y = 2
  auto plan = planner.Plan({}, start_, queued);
  ASSERT_TRUE(plan.ok()) << plan.status();
  ASSERT_EQ(plan->actions.size(), 5u * 5u * 2u);
  for (size_t i = 0; i < queued.size(); ++i) EXPECT_NEAR(plan->actions[i], queued[i], 1e-5) << "value " << i;
  auto reached = Execute(plan->actions);
  EXPECT_TRUE(reached->IsSuccess(goal_state_)) << "distance " << reached->DistanceToGoal(goal_state_);
  // More queued rows than the plan has: refused, naming them.
  std::vector<double> too_many(2 * 26, 0.0);
  auto refused = planner.Plan({}, start_, too_many);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(std::string(refused.status().message()).find("queued: 26 actions"), std::string::npos);
}

TEST_F(SimPlannerTest, StateCostImaginesExactlyWhatTheSimulatorDoes) {
  // Two samples, one elite, one iteration: the plan is the elite itself, so its predicted cost must be
  // exactly the distance that executing it gives.
  SimPlannerOptions o = Options(SimCost::kState);
  o.cem = {5, 2, 1, 1, 1.0f, 3};
  SimPlanner planner(*model_, MakeEnv(), o, pool_);
  ASSERT_TRUE(planner.StartEpisode(1, goal_).ok());
  std::vector<double> moving = {1.0, 1.0, 0.8, 0.5};  // a moving start: zero actions still go somewhere
  auto plan = planner.Plan({}, moving, {});
  ASSERT_TRUE(plan.ok()) << plan.status();
  auto env = Execute(plan->actions, moving);
  EXPECT_FLOAT_EQ(static_cast<float>(env->DistanceToGoal(goal_state_)),
                  static_cast<float>(plan->predicted_cost));
  EXPECT_GT(plan->predicted_cost, 0.0);
}

TEST_F(SimPlannerTest, LatentCostReachesTheGoalAndMatchesTheModelObjective) {
  SimPlanner planner(*model_, MakeEnv(), Options(SimCost::kLatent), pool_);
  ASSERT_TRUE(planner.StartEpisode(1, goal_).ok());
  auto plan = planner.Plan({}, start_, {});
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
  auto plan = planner.Plan({}, moving, {});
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
  EXPECT_FALSE(planner.Plan({}, start_, {}).ok());
}

// Raw <-> normalized conversions cover every value of a stacked buffer (an earlier version converted only
// the first 1/dim of each buffer: the proprio's x alone, half of each action chunk, so the robot executed
// zeros for the second half of every plan).
TEST_F(SimPlannerTest, RawConversionsCoverEveryValue) {
  const auto& ac = model_->config().action;
  std::vector<double> raw(static_cast<size_t>(model_->step_action_dim()) * 5);
  for (size_t i = 0; i < raw.size(); ++i) raw[i] = 0.9 * std::sin(0.7 * static_cast<double>(i) + 0.3);
  const std::vector<float> norm = NormalizeRaw(ac, raw);
  ASSERT_EQ(norm.size(), raw.size());
  for (size_t i = 0; i < raw.size(); ++i) {
    const size_t d = i % ac.dim;
    EXPECT_NEAR(norm[i], (raw[i] - ac.mean[d]) / ac.std[d], 1e-5) << i;
  }
  const std::vector<double> back = DenormalizeToRaw(ac, norm);
  ASSERT_EQ(back.size(), raw.size());
  for (size_t i = 0; i < raw.size(); ++i) EXPECT_NEAR(back[i], raw[i], 1e-5) << i;
  // Every proprio component reaches the embedding: the goal at rest differs from the goal moving.
  std::vector<double> moving = goal_.proprio;
  moving[moving.size() - 1] += 1.0;
  EXPECT_NE(EmbedRawProprio(*model_, moving), EmbedRawProprio(*model_, goal_.proprio));
}

TEST_F(SimPlannerTest, ModelPlannerReturnsEveryPlannedActionInRawUnits) {
  MpcOptions mpc;
  mpc.cem = {5, 30, 5, 2, 1.0f, 3};
  auto planner = ModelPlanner::Create(*model_, mpc, -1.0f, pool_);
  ASSERT_TRUE(planner.ok()) << planner.status();
  ASSERT_TRUE((*planner)->StartEpisode(1, goal_).ok());
  ObservedFrame now;
  now.rgb.resize(goal_.rgb.size());
  ASSERT_TRUE(env_->Render(now.rgb).ok());
  now.proprio = env_->Proprio();
  const ObservedFrame* history[] = {&now};
  auto plan = (*planner)->Plan(history, {}, {});
  ASSERT_TRUE(plan.ok()) << plan.status();
  ASSERT_EQ(plan->actions.size(), 5u * static_cast<size_t>(model_->step_action_dim()));
  // A CEM mean denormalized is exactly 0.0 only by accident; an unconverted tail would be all zeros.
  int zeros = 0;
  for (double a : plan->actions) zeros += a == 0.0;
  EXPECT_EQ(zeros, 0);
  const auto& bounds = model_->config().action;
  for (size_t i = 0; i < plan->actions.size(); ++i) {
    EXPECT_GE(plan->actions[i], bounds.low[i % bounds.dim] - 1e-6) << i;
    EXPECT_LE(plan->actions[i], bounds.high[i % bounds.dim] + 1e-6) << i;
  }
}

}  // namespace
}  // namespace sparseplan::eval
