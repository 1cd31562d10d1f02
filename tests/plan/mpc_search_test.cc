// MpcSearch, the one MPC step both MpcPlanner and the server run: the warm-start shift, the per-step seed,
// the subset choice (a CLS-token model never consults its selector), Start's checks, an early Stop, and
// a search driven by hand equal to CemPlan on the same subset and seed.
#include "core/plan/mpc_search.h"

#include <memory>
#include <vector>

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

TEST(ShiftedPlanTest, ShiftsByTheExecutedStepsAndRestartsTheTailAtZero) {
  const std::vector<float> previous = {1, 2, 3, 4, 5, 6};  // H = 3 steps of 2
  EXPECT_EQ(ShiftedPlan(previous, 1, 3, 2), (std::vector<float>{3, 4, 5, 6, 0, 0}));
  EXPECT_EQ(ShiftedPlan(previous, 2, 3, 2), (std::vector<float>{5, 6, 0, 0, 0, 0}));
  // Nothing carries over: a cold start.
  EXPECT_TRUE(ShiftedPlan(previous, 0, 3, 2).empty());
  EXPECT_TRUE(ShiftedPlan(previous, 3, 3, 2).empty());
  EXPECT_TRUE(ShiftedPlan({}, 1, 3, 2).empty());
  EXPECT_TRUE(ShiftedPlan(previous, 1, 2, 2).empty());  // another horizon's plan
}

TEST(MpcStepSeedTest, AFreshStreamPerStepFromOneBase) {
  // The formula is part of the contract: evaluation results and the served Stream both follow it.
  EXPECT_EQ(MpcStepSeed(11, 0), 11 + 0x9E3779B97F4A7C15ull);
  EXPECT_EQ(MpcStepSeed(11, 2), 11 + 3 * 0x9E3779B97F4A7C15ull);
  EXPECT_NE(MpcStepSeed(11, 1), MpcStepSeed(12, 1));
}

class MpcSearchTest : public testing::Test {
 protected:
  void SetUp() override { model_ = Make(io::SmallConfig()); }

  std::unique_ptr<WorldModel> Make(io::ModelConfig c) {
    auto wm = WorldModel::Create(io::MakeRandomModelBundle(c, 81));
    EXPECT_TRUE(wm.ok()) << wm.status();
    const int T = (*wm)->predictor_tokens(), E = (*wm)->visual_width();
    Rng rng(82);
    auto fill = [&](std::vector<float>& v, size_t n) {
      v.resize(n);
      for (float& x : v) x = static_cast<float>(rng.Normal());
    };
    fill(visual_, static_cast<size_t>(T) * E);
    fill(goal_visual_, static_cast<size_t>(T) * E);
    fill(proprio_, c.proprio.dim);
    fill(goal_proprio_, c.proprio.dim);
    return wm.ok() ? std::move(*wm) : nullptr;
  }

  MpcSearchInputs Inputs() const {
    MpcSearchInputs in;
    in.context = {1, visual_.data(), proprio_.data(), nullptr, goal_visual_.data(), goal_proprio_.data(), {}};
    in.cem.horizon = 2;
    in.cem.samples = 8;
    in.cem.topk = 2;
    in.cem.iterations = 3;
    in.cem.seed = 5;
    in.drop_ratio = 0.5f;
    return in;
  }

  void Drive(const WorldModel& model, MpcSearch& s) {
    while (!s.done()) {
      RunRollouts(model, std::span<const RolloutProblem>(&s.problem(), 1), scratch_, pool_,
                  s.mutable_stats());
      s.Update();
    }
  }

  std::unique_ptr<WorldModel> model_;
  std::vector<float> visual_, proprio_, goal_visual_, goal_proprio_;
  ComputePool pool_{2};
  RolloutScratch scratch_;
};

TEST_F(MpcSearchTest, DrivenByHandItIsCemPlanOnTheChosenSubset) {
  TokenSelector selector(SelectorKind::kRandom, model_->config().encoder.grid(), 9);
  auto search = MpcSearch::Start(*model_, selector, Inputs());
  ASSERT_TRUE(search.ok()) << search.status();
  EXPECT_EQ((*search)->subset().size(), KeptCount(model_->num_patches(), 0.5f));
  Drive(*model_, **search);
  EXPECT_EQ((*search)->iterations_run(), 3);

  RolloutContext ctx = Inputs().context;
  ctx.subset = (*search)->subset().indices;
  auto cem = CemPlan(*model_, ctx, Inputs().cem, scratch_, pool_);
  ASSERT_TRUE(cem.ok()) << cem.status();
  EXPECT_EQ((*search)->plan(), cem->mean);
  EXPECT_EQ((*search)->best_costs(), cem->best_costs);
  // The raw chunk is the plan denormalized.
  const int64_t rows = 2 * model_->config().frameskip;
  std::vector<float> raw(rows * model_->config().action.dim);
  DenormalizeVectors(model_->config().action, cem->mean.data(), static_cast<int64_t>(raw.size()), raw.data());
  EXPECT_EQ((*search)->RawActions(rows), raw);
}

TEST_F(MpcSearchTest, StopEndsTheSearchWithThePlanSoFar) {
  TokenSelector selector(SelectorKind::kFull, model_->config().encoder.grid(), 9);
  auto search = MpcSearch::Start(*model_, selector, Inputs());
  ASSERT_TRUE(search.ok()) << search.status();
  MpcSearch& s = **search;
  RunRollouts(*model_, std::span<const RolloutProblem>(&s.problem(), 1), scratch_, pool_);
  s.Update();
  s.Stop();
  EXPECT_TRUE(s.done());
  EXPECT_EQ(s.iterations_run(), 1);
  EXPECT_EQ(s.best_costs().size(), 1u);
}

TEST_F(MpcSearchTest, StartChecksTheStepAndNamesTheField) {
  TokenSelector selector(SelectorKind::kRandom, model_->config().encoder.grid(), 9);
  MpcSearchInputs in = Inputs();
  in.drop_ratio = 1.0f;
  EXPECT_THAT(std::string(MpcSearch::Start(*model_, selector, in).status().message()),
              HasSubstr("drop_ratio"));
  in = Inputs();
  const std::vector<float> wrong(3, 0.0f);
  in.warm_start = wrong;
  EXPECT_THAT(std::string(MpcSearch::Start(*model_, selector, in).status().message()),
              HasSubstr("warm_start"));
  in = Inputs();
  const std::vector<float> long_prefix(2 * model_->step_action_dim() + 1, 0.0f);
  in.pinned = long_prefix;
  EXPECT_THAT(std::string(MpcSearch::Start(*model_, selector, in).status().message()), HasSubstr("pinned"));
  in = Inputs();
  in.cem.topk = 9;
  EXPECT_THAT(std::string(MpcSearch::Start(*model_, selector, in).status().message()), HasSubstr("cem.topk"));
}

TEST_F(MpcSearchTest, AClsTokenModelImaginesItsOneTokenWithoutConsultingTheSelector) {
  io::ModelConfig c = io::SmallConfig();
  c.predictor.visual_tokens = io::VisualTokens::kCls;
  std::unique_ptr<WorldModel> cls = Make(c);
  ASSERT_NE(cls, nullptr);
  TokenSelector used(SelectorKind::kRandom, c.encoder.grid(), 9),
      fresh(SelectorKind::kRandom, c.encoder.grid(), 9);
  auto search = MpcSearch::Start(*cls, used, Inputs());
  ASSERT_TRUE(search.ok()) << search.status();
  EXPECT_EQ((*search)->subset().indices, std::vector<int32_t>{0});
  EXPECT_EQ((*search)->subset().num_patches, 1);
  Drive(*cls, **search);
  // The selector's state did not advance: its next subset is a fresh selector's first.
  auto next = used.Select(0.5f), first = fresh.Select(0.5f);
  ASSERT_TRUE(next.ok() && first.ok());
  EXPECT_EQ(next->indices, first->indices);
}

}  // namespace
}  // namespace sparseplan
