// Properties every registered env must have: sizes, rendering, determinism (across instances and
// threads), state round trips and input validation.
#include "sim/env.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <thread>
#include <vector>

#include "core/ops/rng.h"
#include "sim/env_registry.h"

namespace sparseplan::sim {
namespace {

struct Rollout {
  std::vector<std::vector<double>> states;
  std::vector<std::vector<uint8_t>> frames;
};

std::unique_ptr<Env> Make(const std::string& name, int size = 64, bool render = true) {
  EnvOptions options;
  options.image_size = size;
  options.render = render;
  absl::StatusOr<std::unique_ptr<Env>> env = MakeEnv(name, options);
  EXPECT_TRUE(env.ok()) << env.status();
  return env.ok() ? *std::move(env) : nullptr;
}

// Random actions from `seed`, `steps` steps.
Rollout RollOut(Env& env, uint64_t seed, int steps) {
  Rollout r;
  absl::StatusOr<Observation> obs = env.Reset(seed);
  EXPECT_TRUE(obs.ok()) << obs.status();
  Rng rng(seed + 1000);
  r.states.push_back(env.State());
  r.frames.push_back(obs->rgb);
  std::vector<double> action(env.action_dim());
  for (int t = 0; t < steps; ++t) {
    for (double& a : action) a = rng.Uniform(-1.0, 1.0);
    obs = env.Step(action);
    EXPECT_TRUE(obs.ok()) << obs.status();
    if (!obs.ok()) break;
    r.states.push_back(env.State());
    r.frames.push_back(obs->rgb);
  }
  return r;
}

class EnvTest : public ::testing::TestWithParam<std::string> {};

TEST_P(EnvTest, ResetStepRenderHaveConfiguredSizes) {
  for (int size : {64, 224}) {
    std::unique_ptr<Env> env = Make(GetParam(), size);
    ASSERT_NE(env, nullptr);
    EXPECT_EQ(env->name(), GetParam());
    absl::StatusOr<Observation> obs = env->Reset(3);
    ASSERT_TRUE(obs.ok()) << obs.status();
    EXPECT_EQ(obs->rgb.size(), static_cast<size_t>(size * size * 3));
    EXPECT_EQ(static_cast<int>(obs->proprio.size()), env->proprio_dim());
    EXPECT_EQ(static_cast<int>(env->State().size()), env->state_dim());
    ActionBounds bounds = env->action_bounds();
    ASSERT_EQ(static_cast<int>(bounds.low.size()), env->action_dim());
    std::vector<double> action(env->action_dim(), 0.3);
    obs = env->Step(action);
    ASSERT_TRUE(obs.ok()) << obs.status();
    EXPECT_EQ(obs->rgb.size(), static_cast<size_t>(size * size * 3));
    // The frame is not blank: it has at least three distinct colours (background, scene, agent).
    std::vector<uint32_t> colours;
    for (size_t i = 0; i < obs->rgb.size(); i += 3) {
      uint32_t c = obs->rgb[i] << 16 | obs->rgb[i + 1] << 8 | obs->rgb[i + 2];
      if (std::find(colours.begin(), colours.end(), c) == colours.end()) colours.push_back(c);
      if (colours.size() >= 3) break;
    }
    EXPECT_GE(colours.size(), 3u);
    EXPECT_GT(env->control_dt(), 0.0);
  }
}

TEST_P(EnvTest, SameSeedAndActionsAreBitwiseIdentical) {
  std::unique_ptr<Env> a = Make(GetParam());
  std::unique_ptr<Env> b = Make(GetParam());
  Rollout ra = RollOut(*a, 11, 20);
  Rollout rb = RollOut(*b, 11, 20);
  ASSERT_EQ(ra.states.size(), rb.states.size());
  for (size_t t = 0; t < ra.states.size(); ++t) {
    ASSERT_EQ(std::memcmp(ra.states[t].data(), rb.states[t].data(), ra.states[t].size() * sizeof(double)), 0)
        << "step " << t;
    ASSERT_EQ(ra.frames[t], rb.frames[t]) << "step " << t;
  }
  // The same env instance, reset again, repeats itself too; another seed does not.
  Rollout again = RollOut(*a, 11, 20);
  EXPECT_EQ(again.states, ra.states);
  Rollout other = RollOut(*a, 12, 20);
  EXPECT_NE(other.states, ra.states);
}

TEST_P(EnvTest, DeterministicAcrossThreads) {
  Rollout reference;
  {
    std::unique_ptr<Env> env = Make(GetParam());
    reference = RollOut(*env, 5, 15);
  }
  std::vector<Rollout> results(2);
  std::vector<std::thread> threads;
  for (int i = 0; i < 2; ++i) {
    threads.emplace_back([&, i] {
      std::unique_ptr<Env> env = Make(GetParam());
      results[i] = RollOut(*env, 5, 15);
    });
  }
  for (std::thread& t : threads) t.join();
  for (const Rollout& r : results) {
    EXPECT_EQ(r.states, reference.states);
    EXPECT_EQ(r.frames, reference.frames);
  }
}

TEST_P(EnvTest, RenderingDoesNotChangeThePhysics) {
  std::unique_ptr<Env> with = Make(GetParam(), 64, true);
  std::unique_ptr<Env> without = Make(GetParam(), 64, false);
  Rollout a = RollOut(*with, 8, 15);
  Rollout b = RollOut(*without, 8, 15);
  EXPECT_EQ(a.states, b.states);
  EXPECT_TRUE(b.frames.back().empty());
}

TEST_P(EnvTest, SetStateReproducesFrameAndContinuation) {
  std::unique_ptr<Env> env = Make(GetParam());
  Rollout r = RollOut(*env, 21, 12);
  std::unique_ptr<Env> other = Make(GetParam());
  ASSERT_TRUE(other->Reset(999).ok());
  ASSERT_TRUE(other->SetState(r.states[6]).ok());
  EXPECT_EQ(other->State(), r.states[6]);
  std::vector<uint8_t> frame(64 * 64 * 3);
  ASSERT_TRUE(other->Render(frame).ok());
  EXPECT_EQ(frame, r.frames[6]);
}

TEST_P(EnvTest, GoalsAreDeterministicAndReachableByDefinition) {
  std::unique_ptr<Env> env = Make(GetParam());
  ASSERT_TRUE(env->Reset(4).ok());
  std::vector<double> g1 = env->SampleGoalState(77);
  std::vector<double> g2 = env->SampleGoalState(77);
  EXPECT_EQ(g1, g2);
  ASSERT_EQ(static_cast<int>(g1.size()), env->state_dim());
  ASSERT_TRUE(env->SetState(g1).ok());
  EXPECT_TRUE(env->IsSuccess(g1));
  EXPECT_NEAR(env->DistanceToGoal(g1), 0.0, 1e-9);
}

TEST_P(EnvTest, RejectsBadInput) {
  std::unique_ptr<Env> env = Make(GetParam());
  std::vector<double> action(env->action_dim(), 0.0);
  EXPECT_EQ(env->Step(action).status().code(), absl::StatusCode::kFailedPrecondition);  // before Reset
  ASSERT_TRUE(env->Reset(1).ok());
  std::vector<double> wrong(env->action_dim() + 1, 0.0);
  EXPECT_EQ(env->Step(wrong).status().code(), absl::StatusCode::kInvalidArgument);
  action[0] = std::nan("");
  EXPECT_EQ(env->Step(action).status().code(), absl::StatusCode::kInvalidArgument);
  std::vector<double> state = env->State();
  state.push_back(0);
  EXPECT_EQ(env->SetState(state).code(), absl::StatusCode::kInvalidArgument);
  std::vector<uint8_t> small(10);
  EXPECT_EQ(env->Render(small).code(), absl::StatusCode::kInvalidArgument);
  // Far out-of-range actions are clipped, not rejected.
  std::vector<double> big(env->action_dim(), 1e6);
  EXPECT_TRUE(env->Step(big).ok());
}

INSTANTIATE_TEST_SUITE_P(AllEnvs, EnvTest, ::testing::ValuesIn(EnvNames()),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });

TEST(EnvRegistryTest, UnknownNameListsTheKnownOnes) {
  absl::StatusOr<std::unique_ptr<Env>> env = MakeEnv("nope", EnvOptions{});
  ASSERT_FALSE(env.ok());
  EXPECT_EQ(env.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(env.status().message().find("pointmaze"), std::string::npos);
}

TEST(EnvRegistryTest, BadOptionsAreInvalidArgument) {
  EnvOptions options;
  options.image_size = 0;
  EXPECT_EQ(MakeEnv("pointmaze", options).status().code(), absl::StatusCode::kInvalidArgument);
  options = EnvOptions{};
  options.assets_dir = "/nonexistent";
  EXPECT_FALSE(MakeEnv("pointmaze", options).ok());
}

}  // namespace
}  // namespace sparseplan::sim
