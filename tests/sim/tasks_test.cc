// Success and distance functions on hand-placed states, and task geometry, for Wall, PushT and
// Block Pushing (PointMaze has its own file).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "sim/block_push.h"
#include "sim/push_t.h"
#include "sim/wall.h"

namespace sparseplan::sim {
namespace {

EnvOptions Small() {
  EnvOptions options;
  options.image_size = 64;
  return options;
}

// Puts the agent at (x, y) (door at `door`, at rest), applies `action` for `steps` steps, returns the state.
std::vector<double> Push(Wall& env, double x, double y, double door, std::vector<double> action, int steps) {
  EXPECT_TRUE(env.SetState(std::vector<double>{x, y, 0, 0, door}).ok());
  for (int t = 0; t < steps; ++t) EXPECT_TRUE(env.Step(action).ok());
  return env.State();
}

EnvOptions RandomDoor() {
  EnvOptions options = Small();
  options.variant = "random-door";
  return options;
}

TEST(WallTest, DoorVariesAndGoalsAreInTheOtherRoom) {
  absl::StatusOr<std::unique_ptr<Wall>> env = Wall::Create(RandomDoor());
  ASSERT_TRUE(env.ok()) << env.status();
  double min_door = 10, max_door = -10;
  for (uint64_t seed = 0; seed < 30; ++seed) {
    ASSERT_TRUE((*env)->Reset(seed).ok());
    const std::vector<double> s = (*env)->State();
    min_door = std::min(min_door, s[4]);
    max_door = std::max(max_door, s[4]);
    EXPECT_LE(std::abs(s[4]), Wall::kMaxDoor);
    const std::vector<double> goal = (*env)->SampleGoalState(seed);
    EXPECT_LT(s[0] * goal[0], 0) << "goal in the agent's room";
    EXPECT_EQ(goal[4], s[4]);
  }
  EXPECT_GT(max_door - min_door, 1.5);
}

TEST(WallTest, SuccessAndDistance) {
  absl::StatusOr<std::unique_ptr<Wall>> env = Wall::Create(RandomDoor());
  ASSERT_TRUE(env.ok());
  ASSERT_TRUE((*env)->Reset(0).ok());
  const std::vector<double> goal = {1.0, 1.0, 0, 0, 0.5};
  ASSERT_TRUE((*env)->SetState(std::vector<double>{1.0, 1.4, 0, 0, 0.5}).ok());
  EXPECT_NEAR((*env)->DistanceToGoal(goal), 0.4, 1e-12);
  EXPECT_TRUE((*env)->IsSuccess(goal));
  ASSERT_TRUE((*env)->SetState(std::vector<double>{1.0, 1.5, 0, 0, 0.5}).ok());
  EXPECT_FALSE((*env)->IsSuccess(goal));  // 0.5 > 0.45 (4.5 px of 65)
  EXPECT_EQ((*env)->SetState(std::vector<double>{0, 0, 0, 0, 5.0}).code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(WallTest, TheWallBlocksAndTheDoorLetsThrough) {
  absl::StatusOr<std::unique_ptr<Wall>> env = Wall::Create(RandomDoor());
  ASSERT_TRUE(env.ok());
  ASSERT_TRUE((*env)->Reset(0).ok());
  // Door at y = 1; start left of the wall at y = -1.5 (no door there) and push right.
  EXPECT_LT(Push(**env, -1.0, -1.5, 1.0, {1.0, 0.0}, 30)[0], 0.0);
  // In front of the door it passes.
  EXPECT_GT(Push(**env, -1.0, 1.0, 1.0, {1.0, 0.0}, 30)[0], 1.0);
  // One step at full speed moves about 0.2 (2 px of 65).
  const double moved = Push(**env, -2.0, 0.0, 1.0, {0.0, 1.0}, 2)[1];
  EXPECT_GT(moved, 0.25);
  EXPECT_LT(moved, 0.45);
}

TEST(WallTest, TheReferenceLayoutHasTheDoorInTheMiddleAndTwiceTheReach) {
  EnvOptions options = Small();
  options.variant = "reference";
  absl::StatusOr<std::unique_ptr<Wall>> env = Wall::Create(options);
  ASSERT_TRUE(env.ok()) << env.status();
  absl::StatusOr<std::unique_ptr<Wall>> by_default = Wall::Create(Small());
  ASSERT_TRUE(by_default.ok()) << by_default.status();
  EXPECT_TRUE((*by_default)->fixed_door()) << "the reference layout is the default";
  EXPECT_EQ((*by_default)->max_speed(), 8.0);
  absl::StatusOr<std::unique_ptr<Wall>> random_door = Wall::Create(RandomDoor());
  ASSERT_TRUE(random_door.ok());
  EXPECT_FALSE((*random_door)->fixed_door());
  EXPECT_EQ((*random_door)->max_speed(), 4.0);
  EXPECT_TRUE((*env)->fixed_door());
  EXPECT_EQ((*env)->max_speed(), 8.0);
  for (uint64_t seed = 0; seed < 20; ++seed) {
    ASSERT_TRUE((*env)->Reset(seed).ok());
    EXPECT_EQ((*env)->State()[4], 0.0);
    const std::vector<double> goal = (*env)->SampleGoalState(seed);
    EXPECT_LT((*env)->State()[0] * goal[0], 0) << "goal in the agent's room";
  }
  // Two steps at full speed move about 0.8 (4 px of 65 per step): the actuators' range follows the layout.
  const double moved = Push(**env, -2.0, 0.0, 0.0, {0.0, 1.0}, 2)[1];
  EXPECT_GT(moved, 0.6);
  EXPECT_LT(moved, 0.85);
  // The middle door lets a straight push through; above it the wall blocks.
  EXPECT_GT(Push(**env, -1.0, 0.0, 0.0, {1.0, 0.0}, 10)[0], 1.0);
  EXPECT_LT(Push(**env, -1.0, 1.2, 0.0, {1.0, 0.0}, 10)[0], 0.0);
}

TEST(WallTest, UnknownVariantIsRejected) {
  EnvOptions options = Small();
  options.variant = "sideways";
  absl::StatusOr<std::unique_ptr<Wall>> env = Wall::Create(options);
  ASSERT_FALSE(env.ok());
  EXPECT_EQ(env.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(env.status().message().find("sideways"), std::string::npos);
}

TEST(PushTTest, SuccessNeedsPositionAndAngle) {
  absl::StatusOr<std::unique_ptr<PushT>> env = PushT::Create(Small());
  ASSERT_TRUE(env.ok()) << env.status();
  ASSERT_TRUE((*env)->Reset(0).ok());
  const std::vector<double> goal = {1.5, 1.5, 0.0, 0.0, std::numbers::pi / 4, 0, 0, 0, 0, 0};
  std::vector<double> s = goal;
  s[2] = 0.15;  // block 0.15 off: within 0.2
  ASSERT_TRUE((*env)->SetState(s).ok());
  EXPECT_TRUE((*env)->IsSuccess(goal));
  EXPECT_NEAR((*env)->DistanceToGoal(goal), 0.15, 1e-9);
  s[0] = 1.5 + 0.15;  // plus the pusher 0.15 off: norm 0.212 > 0.2
  ASSERT_TRUE((*env)->SetState(s).ok());
  EXPECT_FALSE((*env)->IsSuccess(goal));
  s = goal;
  s[4] = goal[4] + 0.3;  // < pi/9
  ASSERT_TRUE((*env)->SetState(s).ok());
  EXPECT_TRUE((*env)->IsSuccess(goal));
  s[4] = goal[4] + 0.4;  // > pi/9
  ASSERT_TRUE((*env)->SetState(s).ok());
  EXPECT_FALSE((*env)->IsSuccess(goal));
  EXPECT_NEAR((*env)->DistanceToGoal(goal), 0.4 * PushT::kAngleWeight, 1e-9);
  s[4] = goal[4] + 2 * std::numbers::pi;  // angles wrap
  ASSERT_TRUE((*env)->SetState(s).ok());
  EXPECT_TRUE((*env)->IsSuccess(goal));
}

TEST(PushTTest, ThePusherMovesTheBlock) {
  absl::StatusOr<std::unique_ptr<PushT>> env = PushT::Create(Small());
  ASSERT_TRUE(env.ok());
  ASSERT_TRUE((*env)->Reset(0).ok());
  // Pusher left of the stem on the line through the centre (stem spans x in [-0.15, 0.15]), pushing right.
  ASSERT_TRUE((*env)->SetState(std::vector<double>{-1.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0}).ok());
  for (int t = 0; t < 15; ++t) ASSERT_TRUE((*env)->Step(std::vector<double>{0.5, 0.0}).ok());
  const std::vector<double> s = (*env)->State();
  EXPECT_GT(s[2], 0.3);         // the block moved right
  EXPECT_GT(s[2] - s[0], 0.1);  // the pusher stays behind it (no tunnelling through the block)
  // Without pushing, friction stops it.
  for (int t = 0; t < 20; ++t) ASSERT_TRUE((*env)->Step(std::vector<double>{-0.2, 0.0}).ok());
  EXPECT_LT(std::abs((*env)->State()[7]), 1e-3);
}

TEST(BlockPushTest, SuccessNeedsBothBlocksOnTheirTargets) {
  absl::StatusOr<std::unique_ptr<BlockPush>> env = BlockPush::Create(Small());
  ASSERT_TRUE(env.ok()) << env.status();
  ASSERT_TRUE((*env)->Reset(0).ok());
  const std::vector<double> goal = (*env)->SampleGoalState(3);
  EXPECT_EQ(goal[2], BlockPush::kTargets[0][0]);
  EXPECT_EQ(goal[6], BlockPush::kTargets[1][1]);
  std::vector<double> s = goal;
  s[0] = -2.0;  // the pusher does not count
  s[2] += 0.2;
  ASSERT_TRUE((*env)->SetState(s).ok());
  EXPECT_TRUE((*env)->IsSuccess(goal));
  EXPECT_NEAR((*env)->DistanceToGoal(goal), 0.2, 1e-9);
  s[6] -= 0.3;  // block 2 out of its target
  ASSERT_TRUE((*env)->SetState(s).ok());
  EXPECT_FALSE((*env)->IsSuccess(goal));
  EXPECT_NEAR((*env)->DistanceToGoal(goal), 0.5, 1e-9);
  // Swapped blocks do not count.
  s = goal;
  std::swap(s[2], s[5]);
  ASSERT_TRUE((*env)->SetState(s).ok());
  EXPECT_FALSE((*env)->IsSuccess(goal));
}

TEST(BlockPushTest, ResetsKeepBlocksApartAndOffTheTargets) {
  absl::StatusOr<std::unique_ptr<BlockPush>> env = BlockPush::Create(Small());
  ASSERT_TRUE(env.ok());
  for (uint64_t seed = 0; seed < 20; ++seed) {
    ASSERT_TRUE((*env)->Reset(seed).ok());
    const std::vector<double> s = (*env)->State();
    EXPECT_GE(std::hypot(s[2] - s[5], s[3] - s[6]), 0.8);
    EXPECT_FALSE((*env)->IsSuccess((*env)->SampleGoalState(seed)));
  }
}

}  // namespace
}  // namespace sparseplan::sim
