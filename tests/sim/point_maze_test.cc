#include "sim/point_maze.h"

#include <gtest/gtest.h>

#include <cmath>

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

TEST(PointMazeTest, VelocityIsClippedAsInD4rl) {
  std::unique_ptr<PointMaze> env = Make();
  ASSERT_TRUE(env->Reset(0).ok());
  ASSERT_TRUE(env->SetState(std::vector<double>{3.0, 1.0, 0.0, 50.0}).ok());
  ASSERT_TRUE(env->Step(std::vector<double>{0.0, 0.0}).ok());
  EXPECT_LE(std::abs(env->State()[3]), 5.0);
}

}  // namespace
}  // namespace sparseplan::sim
