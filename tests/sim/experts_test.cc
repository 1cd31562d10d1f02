// The scripted experts solve their tasks in most seeds, which shows the tasks are solvable.
#include "sim/experts.h"

#include <gtest/gtest.h>

#include <cmath>

#include "sim/env_registry.h"

namespace sparseplan::sim {
namespace {

// Fraction of `episodes` seeds solved within `steps` by the expert (noiseless by default).
double SolveRate(const std::string& name, int episodes, int steps,
                 ExpertOptions acting = {.action_noise = 0}) {
  EnvOptions options;
  options.render = false;  // physics only: the experts read the state
  options.image_size = 64;
  absl::StatusOr<std::unique_ptr<Env>> env = MakeEnv(name, options);
  EXPECT_TRUE(env.ok()) << env.status();
  int solved = 0;
  for (int episode = 0; episode < episodes; ++episode) {
    absl::StatusOr<std::unique_ptr<Expert>> expert = MakeExpert(name, acting);
    EXPECT_TRUE(expert.ok());
    EXPECT_TRUE((*env)->Reset(1000 + episode).ok());
    (*expert)->Begin(**env, 7 * episode + 1);
    EXPECT_FALSE((*env)->IsSuccess((*expert)->goal()));
    for (int t = 0; t < steps; ++t) {
      if ((*env)->IsSuccess((*expert)->goal())) {
        ++solved;
        break;
      }
      absl::StatusOr<Observation> obs = (*env)->Step((*expert)->Act(**env));
      EXPECT_TRUE(obs.ok()) << obs.status();
      if (!obs.ok()) break;
    }
  }
  return static_cast<double>(solved) / episodes;
}

TEST(ExpertsTest, PushTExpertSolvesMostSeeds) { EXPECT_GE(SolveRate("pusht", 20, 600), 0.7); }

TEST(ExpertsTest, NoisyPushTExpertSolvesMostSeeds) {
  EXPECT_GE(SolveRate("pusht", 20, 600, {.action_noise = 0.1}), 0.7);
}

TEST(ExpertsTest, FastPushTExpertSolvesMostSeedsSooner) {
  EXPECT_GE(SolveRate("pusht", 20, 300, {.action_noise = 0, .max_step = 1.0}), 0.7);
}

TEST(ExpertsTest, BlockPushExpertSolvesMostSeeds) { EXPECT_GE(SolveRate("blockpush", 20, 400), 0.7); }

TEST(ExpertsTest, NoisyExpertStillMakesProgress) {
  EXPECT_GE(SolveRate("blockpush", 6, 400, {.action_noise = 0.1}), 0.3);
}

// Without noise an action is the pusher's target offset, which max_step bounds; a slower expert's pusher
// covers less ground in the same steps.
TEST(ExpertsTest, MaxStepBoundsTheTargetOffsetAndSlowsThePusher) {
  EnvOptions options;
  options.render = false;
  auto travel = [&](double max_step) {
    absl::StatusOr<std::unique_ptr<Env>> env = MakeEnv("pusht", options);
    EXPECT_TRUE(env.ok()) << env.status();
    absl::StatusOr<std::unique_ptr<Expert>> expert =
        MakeExpert("pusht", {.action_noise = 0, .max_step = max_step});
    EXPECT_TRUE(expert.ok()) << expert.status();
    double path = 0, largest = 0;
    for (uint64_t seed : {11, 12, 13}) {
      EXPECT_TRUE((*env)->Reset(seed).ok());
      (*expert)->Begin(**env, seed);
      for (int t = 0; t < 20; ++t) {
        const std::vector<double> before = (*env)->State();
        const std::vector<double> action = (*expert)->Act(**env);
        largest = std::max(largest, std::hypot(action[0], action[1]));
        EXPECT_TRUE((*env)->Step(action).ok());
        const std::vector<double> after = (*env)->State();
        path += std::hypot(after[0] - before[0], after[1] - before[1]);
      }
    }
    EXPECT_LE(largest, max_step + 1e-9) << "max_step " << max_step;
    return path;
  };
  const double fast = travel(1.0), slow = travel(0.3);
  EXPECT_LT(slow, 0.7 * fast);
  EXPECT_GT(slow, 0.0);
}

TEST(ExpertsTest, OptionsOutOfRangeAreRefusedByName) {
  absl::Status noise = MakeExpert("pusht", {.action_noise = -0.1}).status();
  EXPECT_EQ(noise.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(noise.message().find("action_noise"), std::string::npos) << noise;
  for (double max_step : {0.0, -1.0, std::nan("")}) {
    absl::Status st = MakeExpert("pusht", {.max_step = max_step}).status();
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(st.message().find("max_step"), std::string::npos) << st;
  }
  EXPECT_FALSE(MakeDatasetPolicy("pusht", "expert", {.max_step = 0}).ok());
}

TEST(ExpertsTest, OnlyPushingEnvsHaveExperts) {
  EXPECT_EQ(MakeExpert("pointmaze", {}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(MakeDatasetPolicy("pointmaze", "").ok());
  EXPECT_FALSE(MakeDatasetPolicy("wall", "expert").ok());
  EXPECT_FALSE(MakeDatasetPolicy("pusht", "greedy").ok());
  EXPECT_EQ(DefaultPolicyKind("pusht"), "expert");
  EXPECT_EQ(DefaultPolicyKind("wall"), "walk");
}

}  // namespace
}  // namespace sparseplan::sim
