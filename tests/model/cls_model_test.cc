// CLS-token models (predictor.visual_tokens "cls", docs/BUNDLE.md): the predictor runs on one token per
// frame built from the encoder's CLS output; encode + rollout uses the CLS token of the history and the goal
// and the cost equals a direct computation from them; the pos_embedding has num_hist rows (spatiotemporal
// and frame variants coincide); subsets other than {0} are rejected; MPC ignores drop ratios and selectors.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "core/model/rollout.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"
#include "core/ops/rng.h"
#include "core/plan/mpc.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

using ::testing::HasSubstr;

std::string Message(const absl::Status& s) { return std::string(s.message()); }

io::ModelConfig ClsConfig(io::PosEmbedding pe = io::PosEmbedding::kSpatioTemporal) {
  io::ModelConfig c = io::SmallConfig();
  c.name = "small-cls";
  c.predictor.visual_tokens = io::VisualTokens::kCls;
  c.predictor.pos_embedding = pe;
  return c;
}

std::vector<uint8_t> RandomPixels(int size, uint64_t seed) {
  Rng rng(seed);
  std::vector<uint8_t> px(static_cast<size_t>(size) * size * 3);
  for (uint8_t& v : px) v = static_cast<uint8_t>(rng.UniformInt(256));
  return px;
}

class ClsModelTest : public testing::Test {
 protected:
  void SetUp() override {
    bundle_ = std::shared_ptr<const io::ModelBundle>(io::MakeRandomModelBundle(ClsConfig(), 77));
    auto wm = WorldModel::Create(bundle_);
    ASSERT_TRUE(wm.ok()) << wm.status();
    model_ = std::move(*wm);
    // Three history frames and a goal, encoded in one call.
    const int size = model_->config().encoder.image_size;
    for (int i = 0; i < 4; ++i) pixels_.push_back(RandomPixels(size, 500 + i));
    std::vector<ImageView> views;
    for (const auto& p : pixels_) views.push_back({p.data(), size, size, 3, 0});
    ComputePool pool(2);
    ASSERT_TRUE(model_->encoder().Encode(views, pool, &enc_).ok());

    Rng rng(5);
    const int Pd = model_->proprio_dim(), A = model_->step_action_dim();
    proprio_.resize(3 * Pd);
    goal_proprio_.resize(Pd);
    actions_.resize(2 * A);
    candidates_.resize(static_cast<size_t>(K) * H * A);
    for (auto* v : {&proprio_, &goal_proprio_, &actions_, &candidates_})
      for (float& x : *v) x = static_cast<float>(0.5 * rng.Normal());
    // History (F0 = 3, T = 1, E) and goal (T = 1, E): the CLS outputs, as WorldModel::PredictorVisual gives.
    const int E = model_->visual_width();
    for (int f = 0; f < 3; ++f) {
      const float* v = model_->PredictorVisual(enc_, f);
      history_visual_.insert(history_visual_.end(), v, v + E);
    }
    goal_visual_.assign(model_->PredictorVisual(enc_, 3), model_->PredictorVisual(enc_, 3) + E);
  }

  RolloutContext Context(const float* history_visual, const float* goal_visual) const {
    RolloutContext c;
    c.history_frames = 3;
    c.history_visual = history_visual;
    c.history_proprio = proprio_.data();
    c.history_actions = actions_.data();
    c.goal_visual = goal_visual;
    c.goal_proprio = goal_proprio_.data();
    c.subset = kSubset;
    return c;
  }

  std::vector<float> RunCosts(const WorldModel& model, const RolloutContext& ctx) const {
    std::vector<float> costs(K, -1.0f);
    RolloutProblem p{ctx, K, H, candidates_.data(), costs.data(), nullptr};
    EXPECT_TRUE(ValidateRolloutProblem(model, p).ok()) << ValidateRolloutProblem(model, p);
    ComputePool pool(2);
    RolloutScratch scratch;
    RunRollouts(model, std::span<const RolloutProblem>(&p, 1), scratch, pool);
    return costs;
  }

  // docs/BUNDLE.md's rollout and cost written out for one token per frame from the encoder's CLS rows:
  // token [cls_f | proprio emb | action emb], one predictor call per step, cost = MSE(final visual, goal
  // CLS) over E + alpha * MSE(final proprio slice, goal proprio emb).
  double DirectCost(int k) const {
    const int E = model_->visual_width(), D = model_->token_width(), A = model_->step_action_dim();
    const int pe = model_->config().proprio.emb_dim, ae = model_->config().action.emb_dim;
    const int Pd = model_->proprio_dim();
    const float* chunk = candidates_.data() + static_cast<size_t>(k) * H * A;
    std::vector<std::vector<float>> frames;
    for (int f = 0; f < 3; ++f) {
      std::vector<float> tok(D);
      std::copy_n(enc_.cls.data() + static_cast<size_t>(f) * E, E,
                  tok.begin());  // the CLS token, not a patch
      model_->EmbedProprio(proprio_.data() + f * Pd, 1, tok.data() + E, pe);
      model_->EmbedActions(f < 2 ? actions_.data() + f * A : chunk, 1, tok.data() + E + pe, ae);
      frames.push_back(tok);
    }
    ComputePool pool(1);
    PredictorScratch scratch;
    const int32_t index = 0;
    std::vector<float> predicted;
    for (int t = 0; t < H; ++t) {
      const int F = std::min<int>(3, static_cast<int>(frames.size()));
      std::vector<float> window;
      for (size_t f = frames.size() - F; f < frames.size(); ++f)
        window.insert(window.end(), frames[f].begin(), frames[f].end());
      const PredictorSample sample{0, F, 1, &index, nullptr};
      EXPECT_TRUE(model_->predictor().Validate(std::span<const PredictorSample>(&sample, 1), F).ok());
      model_->predictor().Forward(std::span<const PredictorSample>(&sample, 1), window.data(), F, scratch,
                                  pool);
      predicted.assign(window.end() - D, window.end());
      if (t + 1 < H) {
        model_->EmbedActions(chunk + (t + 1) * A, 1, predicted.data() + E + pe, ae);
        frames.push_back(predicted);
      }
    }
    double visual = 0, proprio = 0;
    for (int e = 0; e < E; ++e) {
      const double d = static_cast<double>(predicted[e]) - enc_.cls[static_cast<size_t>(3) * E + e];
      visual += d * d;
    }
    std::vector<float> goal_emb(pe);
    model_->EmbedProprio(goal_proprio_.data(), 1, goal_emb.data(), pe);
    for (int j = 0; j < pe; ++j) {
      const double d = static_cast<double>(predicted[E + j]) - goal_emb[j];
      proprio += d * d;
    }
    return visual / E + model_->config().alpha * proprio / pe;
  }

  static constexpr int K = 4, H = 3;
  static constexpr int32_t kSubsetIndex[1] = {0};
  const std::span<const int32_t> kSubset{kSubsetIndex, 1};
  std::shared_ptr<const io::ModelBundle> bundle_;
  std::unique_ptr<WorldModel> model_;
  std::vector<std::vector<uint8_t>> pixels_;
  EncoderOutput enc_;
  std::vector<float> proprio_, goal_proprio_, actions_, candidates_, history_visual_, goal_visual_;
};

TEST_F(ClsModelTest, SizesDistinguishEncoderPatchesFromPredictorTokens) {
  EXPECT_TRUE(model_->cls_tokens());
  EXPECT_EQ(model_->num_patches(), 64);      // the encoder still has P patches
  EXPECT_EQ(model_->predictor_tokens(), 1);  // the predictor sees one token per frame
  EXPECT_EQ(model_->predictor().tokens_per_frame(), 1);
  EXPECT_EQ(bundle_->weights.predictor.pos_embedding.size(), 3u * 84);  // num_hist x D
  EXPECT_EQ(enc_.patch_tokens.size(), 4u * 64 * 64);
  EXPECT_EQ(enc_.cls.size(), 4u * 64);
}

TEST_F(ClsModelTest, PredictorVisualIsTheClsOutput) {
  for (int f = 0; f < 4; ++f) {
    EXPECT_EQ(model_->PredictorVisual(enc_, f), enc_.cls.data() + f * 64) << f;
  }
  // A patch-token model over the same encoder picks the patch tokens.
  io::ModelBundle patch = *bundle_;
  patch.config.predictor.visual_tokens = io::VisualTokens::kPatch;
  patch.weights.predictor.pos_embedding.resize(static_cast<size_t>(patch.config.pos_embedding_rows()) * 84,
                                               0.0f);
  auto wm = WorldModel::Create(std::make_shared<const io::ModelBundle>(patch));
  ASSERT_TRUE(wm.ok()) << wm.status();
  EXPECT_EQ((*wm)->PredictorVisual(enc_, 2), enc_.patch_tokens.data() + 2 * 64 * 64);
}

TEST_F(ClsModelTest, RolloutCostsEqualADirectComputationFromTheClsTokens) {
  const std::vector<float> costs = RunCosts(*model_, Context(history_visual_.data(), goal_visual_.data()));
  for (int k = 0; k < K; ++k) {
    const double expected = DirectCost(k);
    EXPECT_NEAR(costs[k], expected, 1e-5 * expected) << "candidate " << k;
  }
  EXPECT_NE(costs[0], costs[1]);
  // The CLS token is what matters: feeding patch 0 of each frame instead changes every cost.
  std::vector<float> patch0,
      goal_patch0(enc_.patch_tokens.begin() + 3 * 64 * 64, enc_.patch_tokens.begin() + 3 * 64 * 64 + 64);
  for (int f = 0; f < 3; ++f)
    patch0.insert(patch0.end(), enc_.patch_tokens.begin() + f * 64 * 64,
                  enc_.patch_tokens.begin() + f * 64 * 64 + 64);
  const std::vector<float> other = RunCosts(*model_, Context(patch0.data(), goal_patch0.data()));
  for (int k = 0; k < K; ++k) EXPECT_GT(std::abs(other[k] - costs[k]), 1e-4 * costs[k]) << k;
}

TEST_F(ClsModelTest, SpatioTemporalAndFrameEmbeddingsCoincideWithOneToken) {
  // With T = 1 the spatio-temporal row f * T + 0 is the frame row f: same weights, same costs.
  io::ModelBundle frame = *bundle_;
  frame.config.predictor.pos_embedding = io::PosEmbedding::kFrame;
  auto wm = WorldModel::Create(std::make_shared<const io::ModelBundle>(frame));
  ASSERT_TRUE(wm.ok()) << wm.status();
  const RolloutContext ctx = Context(history_visual_.data(), goal_visual_.data());
  EXPECT_EQ(RunCosts(**wm, ctx), RunCosts(*model_, ctx));
}

TEST_F(ClsModelTest, SubsetsOtherThanTheOneTokenAreRejected) {
  std::vector<float> costs(K);
  RolloutProblem p{
      Context(history_visual_.data(), goal_visual_.data()), K, H, candidates_.data(), costs.data(), nullptr};
  EXPECT_TRUE(ValidateRolloutProblem(*model_, p).ok());
  const std::vector<int32_t> two = {0, 1}, one = {1};
  p.context.subset = two;
  EXPECT_THAT(Message(ValidateRolloutProblem(*model_, p)), HasSubstr("subset: size 2 outside 1..1"));
  EXPECT_THAT(Message(ValidateRolloutProblem(*model_, p)),
              HasSubstr("CLS-token model has one token per frame"));
  p.context.subset = one;
  EXPECT_THAT(Message(ValidateRolloutProblem(*model_, p)), HasSubstr("strictly increasing in [0, 1)"));
  const int32_t idx[] = {0, 1};
  const PredictorSample wide{0, 1, 2, idx, nullptr};
  EXPECT_THAT(Message(model_->predictor().Validate(std::span<const PredictorSample>(&wide, 1), 2)),
              HasSubstr("tokens_per_frame 2 outside 1..1"));
}

TEST_F(ClsModelTest, CreateRejectsAPatchSizedPosEmbedding) {
  io::PredictorWeights w = bundle_->weights.predictor;
  w.pos_embedding.resize(static_cast<size_t>(3) * 64 * 84);
  auto p = Predictor::Create(bundle_->config, w);
  EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(p.status()), HasSubstr("predictor.pos_embedding"));
  EXPECT_THAT(Message(p.status()), HasSubstr("3 rows x 84"));
  EXPECT_THAT(Message(p.status()), HasSubstr("'cls'"));
}

TEST_F(ClsModelTest, MpcStepKeepsTheOneTokenWhateverTheDropRatioAndSelector) {
  // The attention selector would need (P) CLS attention: none is passed, so it is never consulted.
  for (SelectorKind kind : {SelectorKind::kRandom, SelectorKind::kAttention, SelectorKind::kLhs}) {
    MpcOptions o;
    o.cem = {2, 8, 2, 2, 1.0f, 3};
    o.drop_ratio = 0.75f;
    o.selector = kind;
    auto planner = MpcPlanner::Create(*model_, o);
    ASSERT_TRUE(planner.ok()) << planner.status();
    ComputePool pool(2);
    RolloutScratch scratch;
    auto step = (*planner)->Step(Context(history_visual_.data(), goal_visual_.data()), {}, scratch, pool);
    ASSERT_TRUE(step.ok()) << SelectorKindName(kind) << ": " << step.status();
    EXPECT_EQ(step->subset.size(), 1) << SelectorKindName(kind);
    EXPECT_EQ(step->subset.num_patches, 1);
    EXPECT_EQ(step->subset.drop_ratio(), 0.0f);
    EXPECT_EQ(step->stats.tokens, int64_t{8} * 2 * (3 + 3));  // samples x iterations x window rows
  }
}

}  // namespace
}  // namespace sparseplan
