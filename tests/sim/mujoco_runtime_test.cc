#include "sim/mujoco_runtime.h"

#include <gtest/gtest.h>

#include <string>

namespace sparseplan::sim {
namespace {

constexpr char kBall[] = R"(
<mujoco>
  <option timestep="0.01"><flag warmstart="disable"/></option>
  <worldbody>
    <geom type="plane" size="1 1 0.1"/>
    <body pos="0 0 0.5"><freejoint/><geom type="sphere" size="0.1"/></body>
  </worldbody>
</mujoco>)";

TEST(MujocoRuntimeTest, LoadsAndSteps) {
  absl::StatusOr<ModelPtr> model = LoadModelFromString(kBall, "ball");
  ASSERT_TRUE(model.ok()) << model.status();
  absl::StatusOr<DataPtr> data = MakeData(model->get());
  ASSERT_TRUE(data.ok()) << data.status();
  ASSERT_TRUE(StepPhysics(model->get(), data->get(), 10, "ball").ok());
  EXPECT_LT((*data)->qpos[2], 0.5);  // it falls
}

TEST(MujocoRuntimeTest, BadXmlIsAnErrorNotAPrompt) {
  absl::StatusOr<ModelPtr> model =
      LoadModelFromString("<mujoco><worldbody><geom type='nope'/></worldbody></mujoco>", "bad");
  ASSERT_FALSE(model.ok());
  EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(model.status().message().find("bad"), std::string::npos);
}

TEST(MujocoRuntimeTest, MissingFileIsAnError) {
  absl::StatusOr<ModelPtr> model = LoadModel("/nonexistent/model.xml");
  ASSERT_FALSE(model.ok());
  EXPECT_NE(model.status().message().find("/nonexistent/model.xml"), std::string::npos);
}

TEST(MujocoRuntimeTest, FeaturesNewerThan22AreRejected) {
  // <frame> and the implicitfast integrator arrived after 2.2.
  EXPECT_FALSE(LoadModelFromString("<mujoco><option integrator='implicitfast'/></mujoco>", "new").ok());
  EXPECT_FALSE(LoadModelFromString("<mujoco><worldbody><frame/></worldbody></mujoco>", "new").ok());
}

TEST(MujocoRuntimeTest, UnstableSimulationIsAnError) {
  constexpr char kStiff[] = R"(
<mujoco>
  <option timestep="0.01"/>
  <worldbody>
    <body><joint type="slide" axis="1 0 0" stiffness="1e12"/><geom type="sphere" size="0.1" mass="1e-6"/></body>
  </worldbody>
</mujoco>)";
  absl::StatusOr<ModelPtr> model = LoadModelFromString(kStiff, "stiff");
  ASSERT_TRUE(model.ok()) << model.status();
  absl::StatusOr<DataPtr> data = MakeData(model->get());
  ASSERT_TRUE(data.ok());
  (*data)->qpos[0] = 0.1;
  absl::Status status = StepPhysics(model->get(), data->get(), 200, "stiff");
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition) << status;
  EXPECT_NE(status.message().find("unstable"), std::string::npos);
}

TEST(MujocoRuntimeTest, MujocoErrorsBecomeStatusNotExit) {
  // The compiler checks the stack itself: a model whose stack is too small fails to load, with a message.
  constexpr char kTinyStack[] = R"(
<mujoco>
  <size nstack="10"/>
  <worldbody><body><freejoint/><geom type="box" size="0.1 0.1 0.1"/></body></worldbody>
</mujoco>)";
  absl::StatusOr<ModelPtr> tiny = LoadModelFromString(kTinyStack, "tiny");
  ASSERT_FALSE(tiny.ok());
  EXPECT_NE(tiny.status().message().find("tiny"), std::string::npos);

  // Shrinking the stack after compiling makes mj_forward raise mju_error from inside the engine; the
  // handler turns it into an exception that unwinds through MuJoCo's C code and comes back as a Status.
  absl::StatusOr<ModelPtr> model = LoadModelFromString(kBall, "ball");
  ASSERT_TRUE(model.ok());
  (*model)->nstack = 10;
  absl::StatusOr<DataPtr> data = MakeData(model->get());
  ASSERT_FALSE(data.ok());
  EXPECT_EQ(data.status().code(), absl::StatusCode::kInternal);
  EXPECT_NE(data.status().message().find("Stack"), std::string::npos) << data.status();
}

TEST(MujocoRuntimeTest, SaveRestoreReproducesTheRun) {
  absl::StatusOr<ModelPtr> model = LoadModelFromString(kBall, "ball");
  ASSERT_TRUE(model.ok());
  absl::StatusOr<DataPtr> data = MakeData(model->get());
  ASSERT_TRUE(data.ok());
  mjModel* m = model->get();
  mjData* d = data->get();
  (*data)->qvel[0] = 0.3;
  ASSERT_TRUE(StepPhysics(m, d, 40, "ball").ok());  // lands and rolls: contacts involved
  PhysicsState saved;
  SaveState(m, d, &saved);
  ASSERT_TRUE(StepPhysics(m, d, 30, "ball").ok());
  std::vector<double> first(d->qpos, d->qpos + m->nq);
  ASSERT_TRUE(RestoreState(m, saved, d).ok());
  ASSERT_TRUE(StepPhysics(m, d, 30, "ball").ok());
  std::vector<double> second(d->qpos, d->qpos + m->nq);
  EXPECT_EQ(first, second);  // bitwise

  PhysicsState wrong = saved;
  wrong.qpos.pop_back();
  EXPECT_EQ(RestoreState(m, wrong, d).code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace sparseplan::sim
