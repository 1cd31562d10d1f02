// Rollouts: RunRollouts equals a step-by-step re-implementation of docs/BUNDLE.md's rollout and cost on top
// of Predictor::Forward; counters match the window schedule; results do not depend on batching, chunking or
// thread count; scratch does not grow across calls; the cost's two terms and alpha; validation messages.
#include "core/model/rollout.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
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

// Everything one RolloutProblem borrows, owned here.
struct ProblemData {
  int history_frames = 1, horizon = 1, candidates_count = 1;
  std::vector<float> visual, proprio, actions, goal_visual, goal_proprio, candidates, costs, final_tokens;
  std::vector<int32_t> subset;
  float alpha = -1.0f;

  RolloutProblem Problem(bool with_final_tokens = false) {
    RolloutProblem p;
    p.context = {history_frames,     visual.data(),       proprio.data(), actions.data(),
                 goal_visual.data(), goal_proprio.data(), subset,         alpha};
    p.num_candidates = candidates_count;
    p.horizon = horizon;
    p.candidates = candidates.data();
    p.costs = costs.data();
    p.final_tokens = with_final_tokens ? final_tokens.data() : nullptr;
    return p;
  }
};

class RolloutTest : public testing::Test {
 protected:
  void SetUp() override {
    auto wm = WorldModel::Create(io::MakeRandomModelBundle(io::SmallConfig(), 41));
    ASSERT_TRUE(wm.ok()) << wm.status();
    model_ = std::move(*wm);
  }

  int P() const { return model_->num_patches(); }
  int E() const { return model_->visual_width(); }
  int D() const { return model_->token_width(); }
  int A() const { return model_->step_action_dim(); }
  int Pd() const { return model_->proprio_dim(); }
  int PE() const { return model_->config().proprio.emb_dim; }

  ProblemData MakeData(int F0, int H, int K, int S, uint64_t seed) const {
    Rng rng(seed);
    auto fill = [&](std::vector<float>& v, size_t n, double scale) {
      v.resize(n);
      for (float& x : v) x = static_cast<float>(rng.Normal() * scale);
    };
    ProblemData d;
    d.history_frames = F0, d.horizon = H, d.candidates_count = K;
    fill(d.visual, static_cast<size_t>(F0) * P() * E(), 1.0);
    fill(d.proprio, static_cast<size_t>(F0) * Pd(), 1.0);
    fill(d.actions, static_cast<size_t>(std::max(F0 - 1, 1)) * A(), 0.5);
    fill(d.goal_visual, static_cast<size_t>(P()) * E(), 1.0);
    fill(d.goal_proprio, Pd(), 1.0);
    fill(d.candidates, static_cast<size_t>(K) * H * A(), 0.5);
    d.costs.assign(K, -1.0f);
    d.final_tokens.assign(static_cast<size_t>(K) * S * D(), 0.0f);
    std::vector<int32_t> perm(P());
    for (int i = 0; i < P(); ++i) perm[i] = i;
    for (int i = 0; i < S; ++i) std::swap(perm[i], perm[i + rng.UniformInt(P() - i)]);
    d.subset.assign(perm.begin(), perm.begin() + S);
    std::sort(d.subset.begin(), d.subset.end());
    return d;
  }

  // docs/BUNDLE.md's rollout for one candidate, one predictor call per step on a one-sample batch.
  // Returns the cost and writes the final predicted frame (S, D).
  double ReferenceRollout(const ProblemData& d, int k, std::vector<float>* final_frame) const {
    const int S = static_cast<int>(d.subset.size()), F0 = d.history_frames,
              num_hist = model_->predictor().num_hist();
    const float* chunk = d.candidates.data() + static_cast<size_t>(k) * d.horizon * A();
    std::vector<std::vector<float>> frames;  // each (S, D)
    for (int f = 0; f < F0; ++f) {
      std::vector<float> frame(static_cast<size_t>(S) * D());
      std::vector<float> pemb(PE()), aemb(model_->config().action.emb_dim);
      model_->EmbedProprio(d.proprio.data() + f * Pd(), 1, pemb.data(), PE());
      const float* act = f + 1 < F0 ? d.actions.data() + f * A() : chunk;  // the last frame carries c_0
      model_->EmbedActions(act, 1, aemb.data(), static_cast<int64_t>(aemb.size()));
      for (int i = 0; i < S; ++i) {
        float* tok = frame.data() + i * D();
        std::copy_n(d.visual.data() + (static_cast<size_t>(f) * P() + d.subset[i]) * E(), E(), tok);
        std::copy(pemb.begin(), pemb.end(), tok + E());
        std::copy(aemb.begin(), aemb.end(), tok + E() + PE());
      }
      frames.push_back(std::move(frame));
    }
    ComputePool pool(1);
    PredictorScratch scratch;
    std::vector<float> predicted;
    for (int t = 0; t < d.horizon; ++t) {
      const int F = std::min<int>(num_hist, static_cast<int>(frames.size()));
      std::vector<float> window;
      for (size_t f = frames.size() - F; f < frames.size(); ++f)
        window.insert(window.end(), frames[f].begin(), frames[f].end());
      const PredictorSample sample{0, F, S, d.subset.data(), nullptr};
      model_->predictor().Forward(std::span<const PredictorSample>(&sample, 1), window.data(),
                                  static_cast<int64_t>(F) * S, scratch, pool);
      predicted.assign(window.end() - static_cast<ptrdiff_t>(S) * D(), window.end());
      if (t + 1 < d.horizon) {
        std::vector<float> aemb(model_->config().action.emb_dim);
        model_->EmbedActions(chunk + (t + 1) * A(), 1, aemb.data(), static_cast<int64_t>(aemb.size()));
        for (int i = 0; i < S; ++i)
          std::copy(aemb.begin(), aemb.end(), predicted.begin() + i * D() + E() + PE());
        frames.push_back(predicted);
      }
    }
    double visual = 0;
    for (int i = 0; i < S; ++i)
      for (int e = 0; e < E(); ++e) {
        const double diff =
            predicted[i * D() + e] - d.goal_visual[static_cast<size_t>(d.subset[i]) * E() + e];
        visual += diff * diff;
      }
    std::vector<float> goal_emb(PE());
    model_->EmbedProprio(d.goal_proprio.data(), 1, goal_emb.data(), PE());
    double proprio = 0;
    for (int j = 0; j < PE(); ++j) {
      const double diff = predicted[E() + j] - goal_emb[j];
      proprio += diff * diff;
    }
    if (final_frame) *final_frame = predicted;
    const double alpha = d.alpha >= 0 ? d.alpha : model_->config().alpha;
    return visual / (static_cast<double>(S) * E()) + alpha * proprio / PE();
  }

  void Run(std::vector<RolloutProblem> problems, int threads = 2, RolloutStats* stats = nullptr) const {
    for (const RolloutProblem& p : problems) ASSERT_TRUE(ValidateRolloutProblem(*model_, p).ok());
    ComputePool pool(threads);
    RolloutScratch scratch;
    RunRollouts(*model_, problems, scratch, pool, stats);
  }

  std::unique_ptr<WorldModel> model_;
};

struct Shape {
  int history_frames, horizon;
};

class RolloutReferenceTest : public RolloutTest, public testing::WithParamInterface<Shape> {};

TEST_P(RolloutReferenceTest, MatchesStepByStepReference) {
  const Shape s = GetParam();
  ProblemData d = MakeData(s.history_frames, s.horizon, 3, 16, 100 + s.history_frames * 10 + s.horizon);
  Run({d.Problem(/*with_final_tokens=*/true)});
  for (int k = 0; k < 3; ++k) {
    std::vector<float> final_frame;
    const double expected = ReferenceRollout(d, k, &final_frame);
    EXPECT_NEAR(d.costs[k], expected, 1e-5 * expected) << "candidate " << k;
    for (size_t j = 0; j < final_frame.size(); ++j)
      ASSERT_NEAR(d.final_tokens[k * final_frame.size() + j], final_frame[j], 1e-5)
          << "candidate " << k << " " << j;
  }
  EXPECT_NE(d.costs[0], d.costs[1]);
}

TEST_P(RolloutReferenceTest, CountersFollowTheWindowSchedule) {
  const Shape s = GetParam();
  const int K = 4, S = 12;
  ProblemData d = MakeData(s.history_frames, s.horizon, K, S, 7);
  RolloutStats stats;
  Run({d.Problem()}, 2, &stats);
  int64_t window_frames = 0;
  for (int t = 0; t < s.horizon; ++t) window_frames += std::min(3, s.history_frames + t);
  EXPECT_EQ(stats.predictor_calls, s.horizon);
  EXPECT_EQ(stats.samples, int64_t{K} * s.horizon);
  EXPECT_EQ(stats.tokens, window_frames * S * K);
  EXPECT_GT(stats.times.predictor_total(), 0.0);
}

INSTANTIATE_TEST_SUITE_P(HistoryAndHorizon, RolloutReferenceTest,
                         testing::Values(Shape{1, 5}, Shape{2, 3}, Shape{3, 2}, Shape{3, 4}, Shape{1, 1}),
                         [](const testing::TestParamInfo<Shape>& info) {
                           return absl::StrCat("F", info.param.history_frames, "H", info.param.horizon);
                         });

TEST_F(RolloutTest, WindowLengthsForOneObservedFrame) {
  // docs/BUNDLE.md: window lengths 1, 2, 3, 3, 3 for F0 = 1, H = 5.
  ProblemData d = MakeData(1, 5, 2, 10, 8);
  RolloutStats stats;
  Run({d.Problem()}, 1, &stats);
  EXPECT_EQ(stats.tokens, (1 + 2 + 3 + 3 + 3) * 10 * 2);
}

TEST_F(RolloutTest, ProblemsInOneCallEqualEachRunAlone) {
  ProblemData a = MakeData(1, 4, 4, 20, 9), b = MakeData(3, 2, 3, 64, 10);
  RolloutStats stats;
  Run({a.Problem(), b.Problem()}, 2, &stats);
  const std::vector<float> joint_a = a.costs, joint_b = b.costs;
  EXPECT_EQ(stats.predictor_calls, 4);  // the longer horizon; b drops out after two steps
  EXPECT_EQ(stats.tokens, (1 + 2 + 3 + 3) * 20 * 4 + (3 + 3) * 64 * 3);
  Run({a.Problem()});
  Run({b.Problem()});
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(joint_a[k], a.costs[k], 1e-6 * std::max(1.0f, a.costs[k])) << k;
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(joint_b[k], b.costs[k], 1e-6 * std::max(1.0f, b.costs[k])) << k;
}

TEST_F(RolloutTest, ChunkedCandidatesEqualCandidatesRunAlone) {
  // 50 items of num_hist * 64 ring rows exceed kRolloutChunkRows (8192): the items are split into groups.
  const int K = 50;
  ASSERT_GT(int64_t{K} * 3 * 64, kRolloutChunkRows);
  ProblemData d = MakeData(1, 2, K, 64, 11);
  Run({d.Problem()});
  for (int k : {0, 41, 42, 43, 49}) {
    ProblemData one = d;
    one.candidates_count = 1;
    one.candidates.assign(d.candidates.begin() + k * 2 * A(), d.candidates.begin() + (k + 1) * 2 * A());
    one.costs.assign(1, -1.0f);
    Run({one.Problem()});
    EXPECT_NEAR(d.costs[k], one.costs[0], 1e-6 * std::max(1.0f, one.costs[0])) << "candidate " << k;
  }
}

TEST_F(RolloutTest, CostsBitwiseIdenticalForAnyThreadCount) {
  ProblemData d = MakeData(2, 3, 8, 32, 12);
  Run({d.Problem()}, 1);
  const std::vector<float> one_thread = d.costs;
  Run({d.Problem()}, 2);
  EXPECT_EQ(std::memcmp(one_thread.data(), d.costs.data(), one_thread.size() * sizeof(float)), 0);
}

TEST_F(RolloutTest, LoneCandidateCostsIdenticalOnOneThreadAndTwo) {
  // The small model: one candidate on 2 threads runs on the calling thread (its operators are too small
  // to split); a large one splits every operator across the pool. Both equal the 1-thread run bitwise.
  for (bool large : {false, true}) {
    if (large) {
      io::ModelConfig c = io::SmallConfig();
      c.predictor.depth = 2;
      c.predictor.heads = 8;
      c.predictor.dim_head = 64;
      c.predictor.mlp_width = 2048;
      auto wm = WorldModel::Create(io::MakeRandomModelBundle(c, 43));
      ASSERT_TRUE(wm.ok()) << wm.status();
      model_ = std::move(*wm);
      ASSERT_GE(model_->predictor().SampleFlops(model_->config().predictor.num_hist, P()),
                kSplitOperatorsMinFlops);
    } else {
      ASSERT_LT(model_->predictor().SampleFlops(model_->config().predictor.num_hist, P()),
                kSplitOperatorsMinFlops);
    }
    ProblemData d = MakeData(3, 2, 1, P(), 13);
    Run({d.Problem()}, 1);
    const std::vector<float> one_thread = d.costs;
    Run({d.Problem()}, 2);
    EXPECT_EQ(std::memcmp(one_thread.data(), d.costs.data(), one_thread.size() * sizeof(float)), 0) << large;
  }
}

TEST_F(RolloutTest, ScratchDoesNotGrowAcrossCallsOfTheSameShape) {
  ProblemData d = MakeData(2, 4, 6, 24, 13);
  ComputePool pool(2);
  RolloutScratch scratch;
  std::vector<RolloutProblem> problems = {d.Problem()};
  auto capacities = [&] {
    return std::vector<size_t>{scratch.ring.capacity(),
                               scratch.input.capacity(),
                               scratch.goal_proprio_emb.capacity(),
                               scratch.samples.capacity(),
                               scratch.predictor.h.capacity(),
                               scratch.predictor.qkv.capacity(),
                               scratch.predictor.attn.capacity(),
                               scratch.predictor.mlp.capacity()};
  };
  RunRollouts(*model_, problems, scratch, pool);
  const std::vector<size_t> after_first = capacities();
  const std::vector<float> first_costs = d.costs;
  for (int call = 0; call < 3; ++call) {
    RunRollouts(*model_, problems, scratch, pool);
    EXPECT_EQ(capacities(), after_first) << "call " << call + 2;
  }
  for (int k = 0; k < 6; ++k) {  // reused scratch does not leak state between calls
    EXPECT_NEAR(d.costs[k], first_costs[k], 1e-6 * first_costs[k]) << k;
  }
}

TEST_F(RolloutTest, CandidateReachingTheGoalCostsZeroWithoutProprio) {
  ProblemData d = MakeData(2, 3, 4, 16, 14);
  Run({d.Problem(/*with_final_tokens=*/true)});
  // Move the goal to candidate 2's predicted final visual tokens and switch off the proprio term.
  const int S = 16;
  for (int i = 0; i < S; ++i)
    std::copy_n(d.final_tokens.data() + (2 * S + i) * D(), E(), d.goal_visual.data() + d.subset[i] * E());
  d.alpha = 0.0f;
  Run({d.Problem()});
  EXPECT_NEAR(d.costs[2], 0.0f, 1e-10);
  for (int k : {0, 1, 3}) EXPECT_GT(d.costs[k], 1e-3) << k;
}

TEST_F(RolloutTest, AlphaWeighsTheProprioTerm) {
  ProblemData d = MakeData(1, 2, 3, 8, 15);
  d.alpha = 0.0f;
  Run({d.Problem(/*with_final_tokens=*/true)});
  const std::vector<float> visual_only = d.costs;
  d.alpha = 2.0f;
  Run({d.Problem()});
  const std::vector<float> alpha2 = d.costs;
  d.alpha = -1.0f;  // the model's objective.alpha (1.0)
  Run({d.Problem()});
  const std::vector<float> model_alpha = d.costs;
  d.alpha = 1.0f;
  Run({d.Problem()});
  std::vector<float> goal_emb(PE());
  model_->EmbedProprio(d.goal_proprio.data(), 1, goal_emb.data(), PE());
  for (int k = 0; k < 3; ++k) {
    // The proprio slice of the first kept patch of the final frame against the embedded goal proprio.
    const float* first = d.final_tokens.data() + static_cast<size_t>(k) * 8 * D();
    double proprio = 0;
    for (int j = 0; j < PE(); ++j) proprio += (first[E() + j] - goal_emb[j]) * (first[E() + j] - goal_emb[j]);
    proprio /= PE();
    EXPECT_GT(proprio, 1e-4);
    EXPECT_NEAR(alpha2[k] - visual_only[k], 2.0 * proprio, 1e-5 * alpha2[k]) << k;
    EXPECT_EQ(model_alpha[k], d.costs[k]) << k;
  }
}

TEST_F(RolloutTest, ValidateRejectsBadProblems) {
  ProblemData d = MakeData(2, 3, 2, 8, 16);
  auto expect_error = [&](RolloutProblem p, const std::string& message) {
    const absl::Status st = ValidateRolloutProblem(*model_, p);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << message;
    EXPECT_THAT(Message(st), HasSubstr(message));
  };
  EXPECT_TRUE(ValidateRolloutProblem(*model_, d.Problem()).ok());
  RolloutProblem p = d.Problem();
  p.context.history_frames = 0;
  expect_error(p, "history: 0 frames, the model needs 1..3");
  p.context.history_frames = 4;
  expect_error(p, "history: 4 frames");
  p = d.Problem();
  p.context.history_actions = nullptr;  // needed when F0 > 1
  expect_error(p, "missing history or goal buffers");
  p = d.Problem();
  p.context.goal_visual = nullptr;
  expect_error(p, "missing history or goal buffers");
  p = d.Problem();
  p.context.subset = {};
  expect_error(p, "subset: size 0 outside 1..64");
  const std::vector<int32_t> unsorted = {5, 3}, out_of_range = {3, 64};
  p.context.subset = unsorted;
  expect_error(p, "subset: indices must be strictly increasing");
  p.context.subset = out_of_range;
  expect_error(p, "subset: indices must be strictly increasing");
  p = d.Problem();
  p.num_candidates = 0;
  expect_error(p, "candidates: need at least one");
  p = d.Problem();
  p.horizon = 0;
  expect_error(p, "horizon: must be >= 1");
  p = d.Problem();
  p.costs = nullptr;
  expect_error(p, "missing buffers");
  d.candidates[(1 * 3 + 2) * A() + 7] = std::numeric_limits<float>::quiet_NaN();
  expect_error(d.Problem(), "candidates[1][2][7]: not finite");
  d.candidates[(1 * 3 + 2) * A() + 7] = 0.0f;
  d.candidates[4] = std::numeric_limits<float>::infinity();
  expect_error(d.Problem(), "candidates[0][0][4]: not finite");

  // One observed frame needs no executed actions.
  ProblemData single = MakeData(1, 2, 1, 4, 17);
  RolloutProblem q = single.Problem();
  q.context.history_actions = nullptr;
  EXPECT_TRUE(ValidateRolloutProblem(*model_, q).ok());
}

}  // namespace
}  // namespace sparseplan
