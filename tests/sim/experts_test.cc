// The scripted experts solve their tasks in most seeds, which shows the tasks are solvable.
#include "sim/experts.h"

#include <gtest/gtest.h>

#include "sim/env_registry.h"

namespace sparseplan::sim {
namespace {

// Fraction of `episodes` seeds solved within `steps` by the noiseless expert.
double SolveRate(const std::string& name, int episodes, int steps, double noise = 0.0) {
  EnvOptions options;
  options.render = false;  // physics only: the experts read the state
  options.image_size = 64;
  absl::StatusOr<std::unique_ptr<Env>> env = MakeEnv(name, options);
  EXPECT_TRUE(env.ok()) << env.status();
  int solved = 0;
  for (int episode = 0; episode < episodes; ++episode) {
    absl::StatusOr<std::unique_ptr<Expert>> expert = MakeExpert(name, noise);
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

TEST(ExpertsTest, PushTExpertSolvesMostSeeds) { EXPECT_GE(SolveRate("pusht", 20, 300), 0.7); }

TEST(ExpertsTest, BlockPushExpertSolvesMostSeeds) { EXPECT_GE(SolveRate("blockpush", 20, 400), 0.7); }

TEST(ExpertsTest, NoisyExpertStillMakesProgress) { EXPECT_GE(SolveRate("blockpush", 6, 400, 0.1), 0.3); }

TEST(ExpertsTest, OnlyPushingEnvsHaveExperts) {
  EXPECT_EQ(MakeExpert("pointmaze", 0).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(MakeDatasetPolicy("pointmaze", "", 0).ok());
  EXPECT_FALSE(MakeDatasetPolicy("wall", "expert", 0).ok());
  EXPECT_FALSE(MakeDatasetPolicy("pusht", "greedy", 0).ok());
  EXPECT_EQ(DefaultPolicyKind("pusht"), "expert");
  EXPECT_EQ(DefaultPolicyKind("wall"), "walk");
}

}  // namespace
}  // namespace sparseplan::sim
