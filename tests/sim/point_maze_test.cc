#include "sim/point_maze.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

namespace sparseplan::sim {
namespace {

std::unique_ptr<PointMaze> Make(const std::string& variant = "") {
  EnvOptions options;
  options.image_size = 64;
  options.variant = variant;
  absl::StatusOr<std::unique_ptr<PointMaze>> env = PointMaze::Create(options);
  EXPECT_TRUE(env.ok()) << env.status();
  return env.ok() ? *std::move(env) : nullptr;
}

TEST(PointMazeTest, LayoutMatchesTheMjcfWalls) {
  for (const std::string variant : {"umaze", "medium"}) {
    std::unique_ptr<PointMaze> env = Make(variant);
    ASSERT_NE(env, nullptr);
    const std::vector<std::string>& layout = PointMazeLayout(variant);
    int walls = 0;
    for (size_t i = 0; i < layout.size(); ++i) {
      for (size_t j = 0; j < layout[i].size(); ++j) {
        const std::string name = "wall_" + std::to_string(i) + "_" + std::to_string(j);
        const int id = mj_name2id(env->model(), mjOBJ_GEOM, name.c_str());
        EXPECT_EQ(id >= 0, layout[i][j] == '#') << variant << " " << name;
        walls += layout[i][j] == '#';
      }
    }
    EXPECT_GT(walls, 0);
  }
  EXPECT_EQ(PointMaze::Create(EnvOptions{.variant = "large"}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(PointMazeTest, SuccessAndDistanceOnHandPlacedStates) {
  std::unique_ptr<PointMaze> env = Make();
  ASSERT_TRUE(env->Reset(0).ok());
  const std::vector<double> goal = {3.0, 1.0, 0.0, 0.0};
  ASSERT_TRUE(env->SetState(std::vector<double>{3.0, 1.4, 0.0, 0.0}).ok());
  EXPECT_NEAR(env->DistanceToGoal(goal), 0.4, 1e-12);
  EXPECT_TRUE(env->IsSuccess(goal));
  ASSERT_TRUE(env->SetState(std::vector<double>{3.0, 1.6, 0.0, 0.0}).ok());
  EXPECT_FALSE(env->IsSuccess(goal));
  ASSERT_TRUE(env->SetState(std::vector<double>{1.0, 1.0, 2.0, 0.0}).ok());
  EXPECT_NEAR(env->DistanceToGoal(goal), 2.0, 1e-12);  // velocity does not count
  EXPECT_FALSE(env->IsSuccess(goal));
}

TEST(PointMazeTest, WallsStopTheAgent) {
  std::unique_ptr<PointMaze> env = Make();
  ASSERT_TRUE(env->Reset(0).ok());
  // Free cell (1, 1); the wall row x = 2 covers y = 1. Push towards +x for a while.
  ASSERT_TRUE(env->SetState(std::vector<double>{1.0, 1.0, 0.0, 0.0}).ok());
  for (int t = 0; t < 40; ++t) ASSERT_TRUE(env->Step(std::vector<double>{1.0, 0.0}).ok());
  const std::vector<double> s = env->State();
  EXPECT_LT(s[0], 1.5);  // wall face at 1.5, agent radius 0.1
  EXPECT_GT(s[0], 1.3);
}

TEST(PointMazeTest, ResetsInFreeCellsAndGoalsAreFree) {
  std::unique_ptr<PointMaze> env = Make("medium");
  const std::vector<std::string>& layout = PointMazeLayout("medium");
  for (uint64_t seed = 0; seed < 20; ++seed) {
    ASSERT_TRUE(env->Reset(seed).ok());
    for (const std::vector<double>& s : {env->State(), env->SampleGoalState(seed)}) {
      const int i = static_cast<int>(std::lround(s[0])), j = static_cast<int>(std::lround(s[1]));
      EXPECT_EQ(layout[i][j], 'O') << s[0] << "," << s[1];
    }
  }
}

TEST(PointMazeTest, EvaluationStatesAreTheReferencesRandomFreeStates) {
  // The reference (DINO-WM's U-maze wrapper) draws x, y uniformly from [0.5, 3.1]^2 and keeps points with
  // x in [0.5, 1.1] or [2.5, 3.1] (the arms) or, between them, y in [2.5, 3.1] (the connector); its
  // coordinates are ours less 0.2. Velocities are uniform in +-5.2262554.
  std::unique_ptr<PointMaze> env = Make();
  ASSERT_TRUE(env->Reset(0).ok());
  int arms = 0, connector = 0;
  double min_v = 0, max_v = 0;
  const int n = 2000;
  for (uint64_t seed = 0; seed < n; ++seed) {
    const std::optional<std::vector<double>> start = env->SampleStartState(seed);
    ASSERT_TRUE(start.has_value());
    for (const std::vector<double>& s : {*start, env->SampleGoalState(seed)}) {
      const double x = s[0] - 0.2, y = s[1] - 0.2;
      const bool arm = (0.5 <= x && x <= 1.1) || (2.5 <= x && x <= 3.1);
      const bool between = 1.1 < x && x < 2.5 && 2.5 <= y && y <= 3.1;
      ASSERT_TRUE(0.5 <= y && y <= 3.1 && (arm || between)) << s[0] << "," << s[1];
    }
    const double x = (*start)[0] - 0.2;
    arms += (x <= 1.1 || x >= 2.5);
    connector += (x > 1.1 && x < 2.5);
    for (int d = 2; d < 4; ++d) {
      min_v = std::min(min_v, (*start)[d]);
      max_v = std::max(max_v, (*start)[d]);
      EXPECT_LE(std::abs((*start)[d]), PointMaze::kStartSpeed);
    }
    EXPECT_EQ(env->SampleGoalState(seed)[2], 0.0);
  }
  // Uniform by area: arms 2 x 0.6 x 2.6, connector 1.4 x 0.6 (79% / 21%).
  EXPECT_NEAR(static_cast<double>(connector) / n, 0.212, 0.03);
  EXPECT_EQ(arms + connector, n);
  EXPECT_LT(min_v, -5.0);
  EXPECT_GT(max_v, 5.0);
  // Deterministic per seed, and the start is a valid state to begin from.
  EXPECT_EQ(*env->SampleStartState(7), *env->SampleStartState(7));
  ASSERT_TRUE(env->SetState(*env->SampleStartState(7)).ok());
  ASSERT_TRUE(env->Step(std::vector<double>{0.0, 0.0}).ok());
}

TEST(PointMazeTest, VelocityIsClippedAsInD4rl) {
  std::unique_ptr<PointMaze> env = Make();
  ASSERT_TRUE(env->Reset(0).ok());
  ASSERT_TRUE(env->SetState(std::vector<double>{3.0, 1.0, 0.0, 50.0}).ok());
  ASSERT_TRUE(env->Step(std::vector<double>{0.0, 0.0}).ok());
  EXPECT_LE(std::abs(env->State()[3]), 5.0);
}

}  // namespace
}  // namespace sparseplan::sim
