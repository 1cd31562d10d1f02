// MpcPlanner: Create validates its options; Step returns the executed part of the CEM plan in raw units
// within the raw bounds, on a subset of the configured size; steps are reproducible from the seeds, each step
// reseeds CEM, warm start shifts the previous plan, and ResetEpisode restarts the episode.
#include "core/plan/mpc.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/imagine/token_subset.h"
#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "core/model/embedders.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"
#include "core/ops/rng.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

using ::testing::HasSubstr;

std::string Message(const absl::Status& s) { return std::string(s.message()); }

class MpcPlannerTest : public testing::Test {
 protected:
  void SetUp() override {
    io::ModelConfig c = io::SmallConfig();
    c.action.mean = {0.1f, -0.2f};
    c.action.std = {0.5f, 2.0f};
    c.action.low = {-1.0f, -0.5f};
    c.action.high = {1.0f, 1.5f};
    auto wm = WorldModel::Create(io::MakeRandomModelBundle(c, 71));
    ASSERT_TRUE(wm.ok()) << wm.status();
    model_ = std::move(*wm);
    Rng rng(72);
    const int P = model_->num_patches(), E = model_->visual_width();
    auto fill = [&](std::vector<float>& v, size_t n) {
      v.resize(n);
      for (float& x : v) x = static_cast<float>(rng.Normal());
    };
    fill(visual_, static_cast<size_t>(P) * E);
    fill(proprio_, 4);
    fill(goal_visual_, static_cast<size_t>(P) * E);
    fill(goal_proprio_, 4);
    fill(attention_, P);
    for (float& a : attention_) a = std::abs(a);
  }

  RolloutContext Context() const {
    return {1, visual_.data(), proprio_.data(), nullptr, goal_visual_.data(), goal_proprio_.data(), {}};
  }

  static MpcOptions Options() {
    MpcOptions o;
    o.cem.horizon = 3;
    o.cem.samples = 8;
    o.cem.topk = 2;
    o.cem.iterations = 2;
    o.cem.seed = 11;
    o.drop_ratio = 0.5f;
    o.selector = SelectorKind::kRandom;
    o.selector_seed = 12;
    return o;
  }

  std::unique_ptr<MpcPlanner> Make(const MpcOptions& o) const {
    auto p = MpcPlanner::Create(*model_, o);
    EXPECT_TRUE(p.ok()) << p.status();
    return p.ok() ? std::move(*p) : nullptr;
  }

  MpcStep Step(MpcPlanner& planner) {
    auto s = planner.Step(Context(), attention_, scratch_, pool_);
    EXPECT_TRUE(s.ok()) << s.status();
    return s.ok() ? std::move(*s) : MpcStep{};
  }

  std::unique_ptr<WorldModel> model_;
  std::vector<float> visual_, proprio_, goal_visual_, goal_proprio_, attention_;
  ComputePool pool_{2};
  RolloutScratch scratch_;
};

TEST_F(MpcPlannerTest, CreateRejectsBadOptions) {
  struct Case {
    void (*mutate)(MpcOptions&);
    std::string message;
  } cases[] = {
      {[](MpcOptions& o) { o.drop_ratio = 1.0f; }, "drop_ratio: 1 outside [0, 1)"},
      {[](MpcOptions& o) { o.drop_ratio = -0.5f; }, "drop_ratio"},
      {[](MpcOptions& o) { o.execute_steps = 4; }, "execute_steps: 4 outside 0..3"},
      {[](MpcOptions& o) { o.execute_steps = -1; }, "execute_steps"},
      {[](MpcOptions& o) { o.cem.topk = 9; }, "cem.topk"},
      {[](MpcOptions& o) { o.cem.horizon = 0; }, "cem.horizon"},
  };
  for (const Case& c : cases) {
    MpcOptions o = Options();
    c.mutate(o);
    auto p = MpcPlanner::Create(*model_, o);
    EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument) << c.message;
    EXPECT_THAT(Message(p.status()), HasSubstr(c.message));
  }
}

TEST_F(MpcPlannerTest, StepReturnsExecutedRawActionsWithinBounds) {
  for (int execute : {0, 1, 3}) {
    MpcOptions o = Options();
    o.execute_steps = execute;
    auto planner = Make(o);
    ASSERT_NE(planner, nullptr);
    const MpcStep s = Step(*planner);
    const int steps = execute == 0 ? o.cem.horizon : execute;
    ASSERT_EQ(s.actions.size(), static_cast<size_t>(steps) * 5 * 2) << "execute_steps " << execute;
    ASSERT_EQ(s.plan.size(), static_cast<size_t>(o.cem.horizon) * 10);
    const io::VectorInputConfig& a = model_->config().action;
    for (size_t i = 0; i < s.actions.size(); ++i) {
      EXPECT_GE(s.actions[i], a.low[i % 2] - 1e-5f) << i;
      EXPECT_LE(s.actions[i], a.high[i % 2] + 1e-5f) << i;
    }
    // The raw actions are the first planned steps, denormalized.
    std::vector<float> expected(s.actions.size());
    DenormalizeVectors(a, s.plan.data(), static_cast<int64_t>(expected.size()), expected.data());
    EXPECT_EQ(s.actions, expected);
    EXPECT_EQ(s.subset.size(), KeptCount(64, 0.5f));
    EXPECT_EQ(s.subset.num_patches, 64);
    EXPECT_EQ(s.stats.predictor_calls, int64_t{o.cem.iterations} * o.cem.horizon);
    EXPECT_EQ(s.stats.tokens, int64_t{o.cem.iterations} * o.cem.samples * (1 + 2 + 3) * s.subset.size());
    EXPECT_GT(s.best_cost, 0.0f);
  }
}

TEST_F(MpcPlannerTest, SubsetSizeFollowsTheDropRatio) {
  for (float drop : {0.0f, 0.75f, 0.9f}) {
    MpcOptions o = Options();
    o.drop_ratio = drop;
    auto planner = Make(o);
    ASSERT_NE(planner, nullptr);
    EXPECT_EQ(Step(*planner).subset.size(), KeptCount(64, drop)) << drop;
  }
}

TEST_F(MpcPlannerTest, FreshPlannersWithTheSameSeedsGiveIdenticalSteps) {
  auto a = Make(Options()), b = Make(Options());
  ASSERT_NE(a, nullptr);
  ASSERT_NE(b, nullptr);
  for (int i = 0; i < 2; ++i) {
    const MpcStep sa = Step(*a), sb = Step(*b);
    EXPECT_EQ(sa.actions, sb.actions) << "step " << i;
    EXPECT_EQ(sa.subset.indices, sb.subset.indices) << "step " << i;
    EXPECT_EQ(sa.best_cost, sb.best_cost) << "step " << i;
  }
  MpcOptions other = Options();
  other.cem.seed = 99;
  auto c = Make(other);
  ASSERT_NE(c, nullptr);
  auto d = Make(Options());
  EXPECT_NE(Step(*c).plan, Step(*d).plan);
}

TEST_F(MpcPlannerTest, EachStepReseedsCemAndRandomSelectorDrawsNewSubsets) {
  MpcOptions o = Options();
  o.selector = SelectorKind::kFull;  // the same tokens every step: only the CEM seed differs
  auto planner = Make(o);
  ASSERT_NE(planner, nullptr);
  const MpcStep first = Step(*planner), second = Step(*planner);
  EXPECT_EQ(first.subset.indices, second.subset.indices);
  EXPECT_NE(first.plan, second.plan);

  auto random = Make(Options());
  ASSERT_NE(random, nullptr);
  EXPECT_NE(Step(*random).subset.indices, Step(*random).subset.indices);
}

TEST_F(MpcPlannerTest, WarmStartShiftsThePreviousPlan) {
  MpcOptions cold = Options(), warm = Options();
  cold.execute_steps = warm.execute_steps = 1;
  warm.warm_start = true;
  auto a = Make(cold), b = Make(warm);
  ASSERT_NE(a, nullptr);
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(Step(*a).plan, Step(*b).plan);  // nothing to warm start from yet
  EXPECT_NE(Step(*a).plan, Step(*b).plan);

  // Executing the whole horizon leaves nothing of the old plan: the warm start is the zero prior again.
  MpcOptions cold_all = Options(), warm_all = Options();
  warm_all.warm_start = true;
  auto c = Make(cold_all), d = Make(warm_all);
  Step(*c);
  Step(*d);
  EXPECT_EQ(Step(*c).plan, Step(*d).plan);
}

TEST_F(MpcPlannerTest, ResetEpisodeRestartsTheStepCounterAndWarmStart) {
  MpcOptions o = Options();
  o.selector = SelectorKind::kFull;
  o.warm_start = true;
  o.execute_steps = 1;
  auto planner = Make(o);
  ASSERT_NE(planner, nullptr);
  const MpcStep first = Step(*planner);
  const MpcStep second = Step(*planner);
  EXPECT_NE(first.plan, second.plan);
  planner->ResetEpisode();
  const MpcStep again = Step(*planner);
  EXPECT_EQ(again.plan, first.plan);
  EXPECT_EQ(again.actions, first.actions);
}

TEST_F(MpcPlannerTest, FixedSelectorKeepsItsSubsetWithinAnEpisode) {
  MpcOptions o = Options();
  o.selector = SelectorKind::kFixed;
  auto planner = Make(o);
  ASSERT_NE(planner, nullptr);
  const TokenSubset first = Step(*planner).subset;
  EXPECT_EQ(Step(*planner).subset.indices, first.indices);
  planner->ResetEpisode();
  EXPECT_NE(Step(*planner).subset.indices, first.indices);
}

TEST_F(MpcPlannerTest, AttentionSelectorUsesAndNeedsClsAttention) {
  MpcOptions o = Options();
  o.selector = SelectorKind::kAttention;
  auto planner = Make(o);
  ASSERT_NE(planner, nullptr);
  const MpcStep s = Step(*planner);
  // The kept patches are the 32 highest scores.
  std::vector<float> sorted = attention_;
  std::sort(sorted.begin(), sorted.end(), std::greater<float>());
  for (int32_t i : s.subset.indices) EXPECT_GE(attention_[i], sorted[31]);
  auto missing = planner->Step(Context(), {}, scratch_, pool_);
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(missing.status()), HasSubstr("cls_attention"));
}

TEST_F(MpcPlannerTest, StepReportsContextErrors) {
  auto planner = Make(Options());
  ASSERT_NE(planner, nullptr);
  RolloutContext ctx = Context();
  ctx.history_frames = 5;
  auto s = planner->Step(ctx, {}, scratch_, pool_);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(s.status()), HasSubstr("history"));
}

}  // namespace
}  // namespace sparseplan
