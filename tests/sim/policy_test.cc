// The data policies: the von Mises sampler against its closed-form moments, and the heading walk's
// step lengths, persistence and determinism.
#include "sim/policy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/ops/rng.h"
#include "sim/wall.h"

namespace sparseplan::sim {
namespace {

// E[cos theta] = I1(kappa) / I0(kappa) for the von Mises distribution; E[sin theta] = 0.
TEST(VonMisesTest, MatchesTheMeanResultantLength) {
  for (const auto& [kappa, expected] : {std::pair{5.0, 0.893389}, std::pair{0.5, 0.242540}}) {
    Rng rng(7);
    const int n = 200000;
    double c = 0, s = 0;
    for (int i = 0; i < n; ++i) {
      const double theta = SampleVonMises(rng, kappa);
      ASSERT_GT(theta, -std::numbers::pi - 1e-12);
      ASSERT_LE(theta, std::numbers::pi + 1e-12);
      c += std::cos(theta);
      s += std::sin(theta);
    }
    EXPECT_NEAR(c / n, expected, 0.005) << "kappa " << kappa;
    EXPECT_NEAR(s / n, 0.0, 0.005) << "kappa " << kappa;
  }
  Rng rng(3);  // kappa 0: uniform, mean cosine 0
  double c = 0;
  for (int i = 0; i < 100000; ++i) c += std::cos(SampleVonMises(rng, 0.0));
  EXPECT_NEAR(c / 100000, 0.0, 0.01);
}

std::unique_ptr<Wall> MakeWall() {
  EnvOptions options;
  options.image_size = 64;
  options.render = false;
  absl::StatusOr<std::unique_ptr<Wall>> env = Wall::Create(options);
  EXPECT_TRUE(env.ok()) << env.status();
  return env.ok() ? *std::move(env) : nullptr;
}

TEST(HeadingWalkTest, LengthsStayInTheirWindowAndHeadingsPersist) {
  std::unique_ptr<Wall> env = MakeWall();
  ASSERT_NE(env, nullptr);
  ASSERT_TRUE(env->Reset(0).ok());
  HeadingWalkOptions o;
  HeadingWalkPolicy walk(o);
  walk.Begin(*env, 11);
  const int n = 20000;
  double sum_length = 0, sum_cos_turn = 0;
  std::vector<double> prev;
  for (int i = 0; i < n; ++i) {
    const std::vector<double> a = walk.Act(*env);
    ASSERT_EQ(a.size(), 2u);
    const double length = std::hypot(a[0], a[1]);
    ASSERT_GE(length, o.length_low - 1e-12);
    ASSERT_LE(length, o.length_high + 1e-12);
    sum_length += length;
    if (!prev.empty()) {
      sum_cos_turn += (a[0] * prev[0] + a[1] * prev[1]) / (length * std::hypot(prev[0], prev[1]));
    }
    prev = a;
  }
  // Truncation to [0.1, 1.0] pulls the mean of N(0.6, 0.3) a little below 0.6.
  EXPECT_NEAR(sum_length / n, 0.58, 0.02);
  // Successive headings differ by a von Mises(5) turn: mean cosine 0.893.
  EXPECT_NEAR(sum_cos_turn / (n - 1), 0.893, 0.01);
}

TEST(HeadingWalkTest, IsDeterministicPerSeedAndTheDatasetKind) {
  std::unique_ptr<Wall> env = MakeWall();
  ASSERT_NE(env, nullptr);
  ASSERT_TRUE(env->Reset(0).ok());
  HeadingWalkPolicy a, b, c;
  a.Begin(*env, 5);
  b.Begin(*env, 5);
  c.Begin(*env, 6);
  bool differs = false;
  for (int i = 0; i < 50; ++i) {
    const std::vector<double> x = a.Act(*env), y = b.Act(*env), z = c.Act(*env);
    EXPECT_EQ(x, y);
    differs = differs || x != z;
  }
  EXPECT_TRUE(differs);
  absl::StatusOr<std::unique_ptr<Policy>> walk = MakeDatasetPolicy("wall", "walk");
  ASSERT_TRUE(walk.ok()) << walk.status();
  EXPECT_NE(dynamic_cast<HeadingWalkPolicy*>(walk->get()), nullptr);
  EXPECT_EQ(MakeDatasetPolicy("wall", "spiral").status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace sparseplan::sim
