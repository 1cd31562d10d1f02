// Goal sources: a random state is the env's SampleGoalState; a segment goal is where the env's dataset
// policy takes the start state (or, with a start offset, a state of the same run), reproducible from its
// seed, and the env is left at the episode's start either way.
#include "bench/eval/goal_source.h"

#include <algorithm>
#include <memory>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "sim/env_registry.h"
#include "sim/policy.h"

namespace sparseplan::eval {
namespace {

using ::testing::HasSubstr;

std::unique_ptr<sim::Env> ResetEnv(const std::string& name, uint64_t seed) {
  sim::EnvOptions options;
  options.render = false;
  auto env = sim::MakeEnv(name, options);
  EXPECT_TRUE(env.ok()) << env.status();
  EXPECT_TRUE((*env)->Reset(seed).ok());
  return *std::move(env);
}

TEST(GoalSourceTest, RandomIsTheEnvsSampleGoalStateAndKeepsTheStart) {
  auto env = ResetEnv("pointmaze", 4);
  const std::vector<double> start = env->State();
  auto goal = MakeGoalState(*env, GoalSpec{}, 123);
  ASSERT_TRUE(goal.ok()) << goal.status();
  EXPECT_EQ(*goal, env->SampleGoalState(123));
  EXPECT_EQ(env->State(), start);
}

TEST(GoalSourceTest, SegmentIsWhereTheDatasetPolicyTakesTheStart) {
  GoalSpec spec;
  spec.source = GoalSource::kSegment;
  spec.segment_steps = 25;
  auto env = ResetEnv("pusht", 4);
  const std::vector<double> start = env->State();
  auto goal = MakeGoalState(*env, spec, 77);
  ASSERT_TRUE(goal.ok()) << goal.status();
  EXPECT_EQ(env->State(), start) << "the env is back at its start";
  EXPECT_GT(env->DistanceToGoal(*goal), 0.0) << "the expert moved in 25 steps";
  // The same policy and seed from the same start, stepped here, end at the same state.
  auto replay = ResetEnv("pusht", 4);
  auto policy = sim::MakeDatasetPolicy("pusht", "", spec.policy);
  ASSERT_TRUE(policy.ok()) << policy.status();
  (*policy)->Begin(*replay, 77);
  for (int i = 0; i < 25; ++i) ASSERT_TRUE(replay->Step((*policy)->Act(*replay)).ok());
  EXPECT_EQ(replay->State(), *goal);
  auto other = MakeGoalState(*env, spec, 78);
  ASSERT_TRUE(other.ok()) << other.status();
  EXPECT_NE(*other, *goal) << "another seed, another segment";
}

TEST(GoalSourceTest, SegmentsBeginAtARandomOffsetIntoTheDatasetPolicysRun) {
  GoalSpec spec;
  spec.source = GoalSource::kSegment;
  spec.segment_steps = 25;
  spec.start_offset_max = 75;
  std::vector<int> offsets;
  for (uint64_t seed : {5, 6, 7, 8}) {
    auto env = ResetEnv("pusht", 9);
    auto goal = MakeGoalState(*env, spec, seed);
    ASSERT_TRUE(goal.ok()) << goal.status();
    // The same run, stepped here: the start is one of its first 76 states, the goal 25 steps after it.
    auto replay = ResetEnv("pusht", 9);
    auto policy = sim::MakeDatasetPolicy("pusht", "", spec.policy);
    ASSERT_TRUE(policy.ok()) << policy.status();
    (*policy)->Begin(*replay, seed);
    std::vector<std::vector<double>> run{replay->State()};
    for (int i = 0; i < 100; ++i) {
      ASSERT_TRUE(replay->Step((*policy)->Act(*replay)).ok());
      run.push_back(replay->State());
    }
    int offset = -1;
    for (int k = 0; k <= 75 && offset < 0; ++k) {
      if (run[k] == env->State()) offset = k;
    }
    ASSERT_GE(offset, 0) << "seed " << seed << ": the start is not among the run's first 76 states";
    EXPECT_EQ(run[offset + 25], *goal) << "seed " << seed;
    offsets.push_back(offset);
  }
  EXPECT_NE(*std::min_element(offsets.begin(), offsets.end()),
            *std::max_element(offsets.begin(), offsets.end()))
      << "the offsets vary with the seed";
  auto env = ResetEnv("pusht", 1);
  spec.start_offset_max = -1;
  auto refused = MakeGoalState(*env, spec, 1);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(std::string(refused.status().message()), HasSubstr("start_offset_max: -1"));
}

TEST(GoalSourceTest, NamesAndDefaults) {
  EXPECT_EQ(*ParseGoalSource("auto", "pusht"), GoalSource::kSegment);
  EXPECT_EQ(*ParseGoalSource("auto", "blockpush"), GoalSource::kSegment);
  EXPECT_EQ(*ParseGoalSource("auto", "pointmaze"), GoalSource::kRandomState);
  EXPECT_EQ(*ParseGoalSource("auto", "wall"), GoalSource::kRandomState);
  EXPECT_EQ(*ParseGoalSource("segment", "pointmaze"), GoalSource::kSegment);
  EXPECT_EQ(*ParseGoalSource("random", "pusht"), GoalSource::kRandomState);
  EXPECT_EQ(GoalSourceName(GoalSource::kSegment), "segment");
  auto bad = ParseGoalSource("dataset", "pusht");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("--goal-source: 'dataset'"));
  auto env = ResetEnv("pusht", 1);
  GoalSpec zero{GoalSource::kSegment, 0, 0.3};
  auto refused = MakeGoalState(*env, zero, 1);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(std::string(refused.status().message()), HasSubstr("segment_steps: 0"));
}

TEST(GoalSourceTest, SegmentExpertOptionsOutOfRangeAreRefused) {
  GoalSpec spec;
  spec.source = GoalSource::kSegment;
  spec.policy.max_step = 0;
  auto env = ResetEnv("pusht", 4);
  absl::StatusOr<std::vector<double>> goal = MakeGoalState(*env, spec, 1);
  EXPECT_EQ(goal.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(goal.status().message().find("max_step"), std::string::npos) << goal.status();
}

}  // namespace
}  // namespace sparseplan::eval
