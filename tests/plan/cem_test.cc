// CEM: converges on analytic quadratic costs to the (clamped) optimum; follows its documented sampling and
// update rules exactly (candidate 0 = clamped mean, bounds, stable elites, unbiased sigma); is reproducible
// from its seed; ValidateCemOptions names the field; CemPlan drives rollouts on a small random model.
// A pinned prefix (real-time chunking) is held exactly and the free values solve the known optimum given it.
#include "core/plan/cem.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"
#include "core/ops/rng.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

using ::testing::HasSubstr;

std::string Message(const absl::Status& s) { return std::string(s.message()); }

constexpr int kStepDim = 2, kHorizon = 3, kPlan = kStepDim * kHorizon;
const std::vector<float> kLow = {-1.0f, -2.0f}, kHigh = {1.0f, 0.5f};

CemOptions ToyOptions() {
  CemOptions o;
  o.horizon = kHorizon;
  o.samples = 200;
  o.topk = 20;
  o.iterations = 30;
  o.init_sigma = 1.0f;
  o.seed = 77;
  return o;
}

// cost(a) = sum (a - target)^2 over the whole (H, step_dim) chunk, for every candidate.
std::vector<float> QuadraticCosts(const CemSearch& s, const std::vector<float>& target) {
  const int n = s.options().samples;
  std::vector<float> costs(n);
  for (int k = 0; k < n; ++k) {
    double c = 0;
    for (int i = 0; i < kPlan; ++i) {
      const double d = s.candidates()[k * kPlan + i] - target[i];
      c += d * d;
    }
    costs[k] = static_cast<float>(c);
  }
  return costs;
}

void ExpectCandidatesInBoundsWithClampedMeanFirst(const CemSearch& s) {
  const std::vector<float>& c = s.candidates();
  ASSERT_EQ(c.size(), static_cast<size_t>(s.options().samples) * kPlan);
  for (int i = 0; i < kPlan; ++i) {
    EXPECT_EQ(c[i], std::clamp(s.mean()[i], kLow[i % kStepDim], kHigh[i % kStepDim]))
        << "iteration " << s.iteration() << " element " << i;
  }
  for (size_t j = 0; j < c.size(); ++j) {
    ASSERT_GE(c[j], kLow[j % kStepDim]) << "iteration " << s.iteration();
    ASSERT_LE(c[j], kHigh[j % kStepDim]) << "iteration " << s.iteration();
  }
}

std::vector<float> Solve(const CemOptions& o, const std::vector<float>& target) {
  CemSearch s(o, kStepDim, kLow, kHigh);
  while (!s.done()) {
    ExpectCandidatesInBoundsWithClampedMeanFirst(s);
    s.Update(QuadraticCosts(s, target));
  }
  EXPECT_EQ(s.iteration(), o.iterations);
  EXPECT_EQ(s.best_costs().size(), static_cast<size_t>(o.iterations));
  return s.mean();
}

TEST(CemSearchTest, ConvergesToAnInteriorOptimum) {
  const std::vector<float> target = {0.3f, -0.5f, 0.7f, 0.1f, -0.2f, -1.6f};
  const std::vector<float> mean = Solve(ToyOptions(), target);
  for (int i = 0; i < kPlan; ++i) EXPECT_NEAR(mean[i], target[i], 0.05) << i;
}

TEST(CemSearchTest, ConvergesToTheClampedOptimumOutsideTheBounds) {
  const std::vector<float> target = {1.8f, -3.0f, -2.5f, 0.9f, 0.2f, -0.4f};
  const std::vector<float> clamped = {1.0f, -2.0f, -1.0f, 0.5f, 0.2f, -0.4f};
  const std::vector<float> mean = Solve(ToyOptions(), target);
  for (int i = 0; i < kPlan; ++i) EXPECT_NEAR(mean[i], clamped[i], 0.05) << i;
}

TEST(CemSearchTest, BestCostsTrackTheLowestCostOfEachIteration) {
  const std::vector<float> target = {0.3f, -0.5f, 0.7f, 0.1f, -0.2f, -1.6f};
  CemSearch s(ToyOptions(), kStepDim, kLow, kHigh);
  std::vector<float> minima;
  while (!s.done()) {
    const std::vector<float> costs = QuadraticCosts(s, target);
    minima.push_back(*std::min_element(costs.begin(), costs.end()));
    s.Update(costs);
  }
  EXPECT_EQ(s.best_costs(), minima);
  EXPECT_LT(minima.back(), 0.01f * minima.front());
}

TEST(CemSearchTest, SamplesFollowTheDocumentedFormula) {
  // Candidate k >= 1, step t, dim d: clamp(float(double(mean) + double(sigma) * rng.Normal())), in that
  // order.
  CemOptions o = ToyOptions();
  o.samples = 6;
  o.topk = 3;
  o.init_sigma = 0.7f;
  const std::vector<float> init = {0.1f, -0.2f, 0.3f, 2.0f, -0.5f, 0.0f};
  CemSearch s(o, kStepDim, kLow, kHigh, init);
  EXPECT_EQ(s.mean(), init);
  EXPECT_EQ(s.sigma(), std::vector<float>(kPlan, 0.7f));
  Rng twin(o.seed);
  for (int k = 0; k < o.samples; ++k) {
    for (int i = 0; i < kPlan; ++i) {
      const float lo = kLow[i % kStepDim], hi = kHigh[i % kStepDim];
      const float expected = k == 0
                                 ? std::clamp(init[i], lo, hi)
                                 : std::clamp(static_cast<float>(static_cast<double>(init[i]) +
                                                                 static_cast<double>(0.7f) * twin.Normal()),
                                              lo, hi);
      ASSERT_EQ(s.candidates()[k * kPlan + i], expected) << "candidate " << k << " element " << i;
    }
  }
}

TEST(CemSearchTest, UpdateUsesTheStableTopkElites) {
  CemOptions o = ToyOptions();
  o.samples = 6;
  o.topk = 3;
  CemSearch s(o, kStepDim, kLow, kHigh);
  const std::vector<float> c = s.candidates();
  // Sorted: 4, then the three-way tie 1, 3, 5 in index order; the top 3 cut the tie after candidate 3.
  const std::vector<float> costs = {0.9f, 0.2f, 0.5f, 0.2f, 0.1f, 0.2f};
  s.Update(costs);
  const int elites[3] = {4, 1, 3};
  for (int i = 0; i < kPlan; ++i) {
    double m = 0;
    for (int e : elites) m += c[e * kPlan + i];
    m /= 3;
    double var = 0;
    for (int e : elites) var += (c[e * kPlan + i] - m) * (c[e * kPlan + i] - m);
    var /= 2;  // unbiased
    EXPECT_NEAR(s.mean()[i], m, 1e-6) << i;
    EXPECT_NEAR(s.sigma()[i], std::sqrt(var), 1e-6) << i;
  }
  EXPECT_EQ(s.best_costs(), std::vector<float>{0.1f});
  EXPECT_EQ(s.iteration(), 1);
}

TEST(CemSearchTest, EqualCostsPickTheFirstCandidates) {
  CemOptions o = ToyOptions();
  o.samples = 10;
  o.topk = 4;
  CemSearch s(o, kStepDim, kLow, kHigh);
  const std::vector<float> c = s.candidates();
  s.Update(std::vector<float>(10, 1.0f));
  for (int i = 0; i < kPlan; ++i) {
    const double m = (static_cast<double>(c[i]) + c[kPlan + i] + c[2 * kPlan + i] + c[3 * kPlan + i]) / 4;
    EXPECT_NEAR(s.mean()[i], m, 1e-6);
  }
}

TEST(CemSearchTest, TopkOneCollapsesSigmaToZero) {
  CemOptions o = ToyOptions();
  o.topk = 1;
  o.iterations = 3;
  CemSearch s(o, kStepDim, kLow, kHigh);
  const std::vector<float> target(kPlan, 0.25f);
  s.Update(QuadraticCosts(s, target));
  EXPECT_EQ(s.sigma(), std::vector<float>(kPlan, 0.0f));
  // With sigma 0 every candidate of the next iteration is the clamped mean.
  for (int k = 1; k < o.samples; ++k)
    for (int i = 0; i < kPlan; ++i) ASSERT_EQ(s.candidates()[k * kPlan + i], s.candidates()[i]);
}

TEST(CemSearchTest, SameSeedSameCandidatesOtherSeedOtherCandidates) {
  const std::vector<float> target = {0.3f, -0.5f, 0.7f, 0.1f, -0.2f, -1.6f};
  CemOptions o = ToyOptions();
  o.iterations = 5;
  CemSearch a(o, kStepDim, kLow, kHigh), b(o, kStepDim, kLow, kHigh);
  o.seed += 1;
  CemSearch c(o, kStepDim, kLow, kHigh);
  EXPECT_NE(a.candidates(), c.candidates());
  while (!a.done()) {
    ASSERT_EQ(a.candidates(), b.candidates()) << "iteration " << a.iteration();
    a.Update(QuadraticCosts(a, target));
    b.Update(QuadraticCosts(b, target));
  }
  EXPECT_EQ(a.mean(), b.mean());
  EXPECT_EQ(a.sigma(), b.sigma());
}

// Real-time chunking: the first step is pinned (one value outside the bounds, which stays unclamped) and
// the cost couples it to the second step, cost = sum_d (a[0,d] + a[1,d] - c_d)^2 + sum_d (a[2,d] - e_d)^2,
// so the known optimum of the free values is a[1] = c - pinned, a[2] = e.
TEST(CemSearchTest, PinnedPrefixIsHeldAndTheRestSolvesGivenIt) {
  const std::vector<float> pinned = {1.5f, -0.4f};  // 1.5 is above kHigh[0]: the robot executes it anyway
  const std::vector<float> c = {1.8f, -0.9f}, e = {-0.6f, 0.2f};
  auto costs = [&](const CemSearch& s) {
    std::vector<float> out(s.options().samples);
    for (int k = 0; k < s.options().samples; ++k) {
      const float* a = s.candidates().data() + k * kPlan;
      double v = 0;
      for (int d = 0; d < kStepDim; ++d) {
        v += std::pow(a[d] + a[kStepDim + d] - c[d], 2) + std::pow(a[2 * kStepDim + d] - e[d], 2);
      }
      out[k] = static_cast<float>(v);
    }
    return out;
  };
  CemSearch s(ToyOptions(), kStepDim, kLow, kHigh, {}, pinned);
  while (!s.done()) {
    for (int k = 0; k < s.options().samples; ++k) {
      ASSERT_EQ(s.candidates()[k * kPlan], pinned[0]) << "candidate " << k;
      ASSERT_EQ(s.candidates()[k * kPlan + 1], pinned[1]) << "candidate " << k;
    }
    s.Update(costs(s));
  }
  EXPECT_EQ(s.mean()[0], pinned[0]);
  EXPECT_EQ(s.mean()[1], pinned[1]);
  EXPECT_EQ(s.sigma()[0], 0.0f);
  EXPECT_EQ(s.sigma()[1], 0.0f);
  EXPECT_NEAR(s.mean()[2], c[0] - pinned[0], 0.02);  // 0.3
  EXPECT_NEAR(s.mean()[3], c[1] - pinned[1], 0.02);  // -0.5
  EXPECT_NEAR(s.mean()[4], e[0], 0.02);
  EXPECT_NEAR(s.mean()[5], e[1], 0.02);
}

TEST(CemSearchTest, PinningDoesNotChangeTheFreeValuesNoise) {
  const std::vector<float> pinned = {0.25f, 0.25f, -0.5f};  // a step and a half
  CemSearch free(ToyOptions(), kStepDim, kLow, kHigh), held(ToyOptions(), kStepDim, kLow, kHigh, {}, pinned);
  for (int k = 0; k < ToyOptions().samples; ++k) {
    for (int i = 0; i < kPlan; ++i) {
      const float expected = i < 3 ? pinned[i] : free.candidates()[k * kPlan + i];
      ASSERT_EQ(held.candidates()[k * kPlan + i], expected) << "candidate " << k << " value " << i;
    }
  }
}

TEST(CemSearchTest, InitMeanOfTheWrongSizeIsIgnored) {
  const std::vector<float> wrong = {0.5f, 0.5f};
  CemSearch s(ToyOptions(), kStepDim, kLow, kHigh, wrong);
  EXPECT_EQ(s.mean(), std::vector<float>(kPlan, 0.0f));
}

TEST(ValidateCemOptionsTest, NamesTheField) {
  EXPECT_TRUE(ValidateCemOptions(CemOptions{}).ok());
  EXPECT_TRUE(ValidateCemOptions(ToyOptions()).ok());
  struct Case {
    void (*mutate)(CemOptions&);
    std::string message;
  } cases[] = {
      {[](CemOptions& o) { o.horizon = 0; }, "cem.horizon: 0 outside 1..64"},
      {[](CemOptions& o) { o.horizon = 65; }, "cem.horizon: 65"},
      {[](CemOptions& o) { o.samples = 1; }, "cem.samples: 1 outside 2..4096"},
      {[](CemOptions& o) { o.samples = 4097; }, "cem.samples"},
      {[](CemOptions& o) { o.topk = 0; }, "cem.topk: 0 outside 1..100"},
      {[](CemOptions& o) { o.topk = 101; }, "cem.topk: 101"},
      {[](CemOptions& o) { o.iterations = 0; }, "cem.iterations: 0 outside 1..100"},
      {[](CemOptions& o) { o.iterations = 101; }, "cem.iterations"},
      {[](CemOptions& o) { o.init_sigma = 0.0f; }, "cem.init_sigma"},
      {[](CemOptions& o) { o.init_sigma = -1.0f; }, "cem.init_sigma"},
      {[](CemOptions& o) { o.init_sigma = 101.0f; }, "cem.init_sigma"},
      {[](CemOptions& o) { o.init_sigma = std::numeric_limits<float>::quiet_NaN(); }, "cem.init_sigma"},
  };
  for (const Case& c : cases) {
    CemOptions o;
    c.mutate(o);
    const absl::Status st = ValidateCemOptions(o);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << c.message;
    EXPECT_THAT(Message(st), HasSubstr(c.message));
  }
}

// ---- CemPlan on a small random model --------------------------------------------------------------------

class CemPlanTest : public testing::Test {
 protected:
  void SetUp() override {
    auto wm = WorldModel::Create(io::MakeRandomModelBundle(io::SmallConfig(), 61));
    ASSERT_TRUE(wm.ok()) << wm.status();
    model_ = std::move(*wm);
    Rng rng(62);
    const int P = model_->num_patches(), E = model_->visual_width();
    auto fill = [&](std::vector<float>& v, size_t n) {
      v.resize(n);
      for (float& x : v) x = static_cast<float>(rng.Normal());
    };
    fill(visual_, static_cast<size_t>(2) * P * E);
    fill(proprio_, 2 * 4);
    fill(actions_, 10);
    fill(goal_visual_, static_cast<size_t>(P) * E);
    fill(goal_proprio_, 4);
    for (int i = 0; i < P; i += 3) subset_.push_back(i);
  }

  RolloutContext Context() const {
    return {
        2,      visual_.data(), proprio_.data(), actions_.data(), goal_visual_.data(), goal_proprio_.data(),
        subset_};
  }

  static CemOptions Options() {
    CemOptions o;
    o.horizon = 3;
    o.samples = 12;
    o.topk = 3;
    o.iterations = 3;
    o.seed = 5;
    return o;
  }

  std::unique_ptr<WorldModel> model_;
  std::vector<float> visual_, proprio_, actions_, goal_visual_, goal_proprio_;
  std::vector<int32_t> subset_;
};

TEST_F(CemPlanTest, RunsOneRolloutBatchPerIteration) {
  ComputePool pool(2);
  RolloutScratch scratch;
  const CemOptions o = Options();
  auto r = CemPlan(*model_, Context(), o, scratch, pool);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->mean.size(), static_cast<size_t>(o.horizon) * model_->step_action_dim());
  EXPECT_EQ(r->sigma.size(), r->mean.size());
  ASSERT_EQ(r->iteration_costs.size(), static_cast<size_t>(o.iterations));
  ASSERT_EQ(r->best_costs.size(), static_cast<size_t>(o.iterations));
  for (int i = 0; i < o.iterations; ++i) {
    ASSERT_EQ(r->iteration_costs[i].size(), static_cast<size_t>(o.samples));
    EXPECT_EQ(r->best_costs[i],
              *std::min_element(r->iteration_costs[i].begin(), r->iteration_costs[i].end()));
    for (float c : r->iteration_costs[i]) EXPECT_GT(c, 0.0f);
  }
  EXPECT_EQ(r->stats.predictor_calls, int64_t{o.iterations} * o.horizon);
  // Windows 2, 3, 3 frames for F0 = 2, over every sample and iteration.
  EXPECT_EQ(r->stats.tokens,
            int64_t{o.iterations} * o.samples * (2 + 3 + 3) * static_cast<int64_t>(subset_.size()));
  const std::vector<float>& low = model_->normalized_action_low();
  const std::vector<float>& high = model_->normalized_action_high();
  for (size_t i = 0; i < r->mean.size(); ++i) {
    EXPECT_GE(r->mean[i], low[i % low.size()]);
    EXPECT_LE(r->mean[i], high[i % high.size()]);
  }
}

TEST_F(CemPlanTest, BitwiseIdenticalForAnyThreadCountAndReproducible) {
  RolloutScratch scratch;
  ComputePool one(1), two(2);
  auto a = CemPlan(*model_, Context(), Options(), scratch, one);
  auto b = CemPlan(*model_, Context(), Options(), scratch, two);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->mean, b->mean);
  EXPECT_EQ(a->iteration_costs, b->iteration_costs);
  CemOptions other = Options();
  other.seed = 6;
  auto c = CemPlan(*model_, Context(), other, scratch, two);
  ASSERT_TRUE(c.ok());
  EXPECT_NE(a->mean, c->mean);
}

TEST_F(CemPlanTest, RejectsBadOptionsInitMeanAndContext) {
  ComputePool pool(1);
  RolloutScratch scratch;
  CemOptions bad = Options();
  bad.topk = 13;
  EXPECT_THAT(Message(CemPlan(*model_, Context(), bad, scratch, pool).status()), HasSubstr("cem.topk"));
  const std::vector<float> init(7, 0.0f);
  auto r = CemPlan(*model_, Context(), Options(), scratch, pool, init);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(r.status()), HasSubstr("init_mean: 7 values, expected 30"));
  RolloutContext ctx = Context();
  ctx.subset = {};
  EXPECT_THAT(Message(CemPlan(*model_, ctx, Options(), scratch, pool).status()), HasSubstr("subset"));
}

TEST_F(CemPlanTest, InitMeanChangesThePlan) {
  ComputePool pool(2);
  RolloutScratch scratch;
  std::vector<float> init(30, 0.0f);
  auto zero_init = CemPlan(*model_, Context(), Options(), scratch, pool, init);
  auto no_init = CemPlan(*model_, Context(), Options(), scratch, pool);
  for (size_t i = 0; i < init.size(); ++i) init[i] = (i % 2 ? 0.8f : -0.8f);
  auto warm = CemPlan(*model_, Context(), Options(), scratch, pool, init);
  ASSERT_TRUE(zero_init.ok() && no_init.ok() && warm.ok());
  EXPECT_EQ(zero_init->mean, no_init->mean);  // empty init means zeros
  EXPECT_NE(warm->mean, no_init->mean);
}

}  // namespace
}  // namespace sparseplan
