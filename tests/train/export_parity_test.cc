// Export + parity: parameters made by the trainer, exported with ExportBundle, load in the engine, and the
// engine's encoder, predictor (every window length, subsets, grouped masks, both positional embeddings,
// CLS-token models) and rollout costs match the trainer's libtorch forward within 1e-4 x max(1, |ref|).
#include <torch/torch.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/model/rollout.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"
#include "gtest/gtest.h"
#include "train/bundle_export.h"
#include "train/grouped_mask.h"
#include "train/predictor_model.h"
#include "train/predictor_training.h"
#include "train/vit_model.h"

namespace sparseplan::train {
namespace {

io::ModelConfig TinyConfig(io::PosEmbedding pe, io::VisualTokens tokens) {
  io::ModelConfig c;
  c.name = "parity";
  c.encoder = {io::EncoderVariant::kDinoV1, 32, 8, 32, 2, 4, 64, 1e-6f, 4, 0.1f, {0.5f, 0.5f, 0.5f},
               {0.5f, 0.5f, 0.5f}};
  c.predictor.depth = 2;
  c.predictor.heads = 2;
  c.predictor.dim_head = 16;
  c.predictor.mlp_width = 64;
  c.predictor.num_hist = 3;
  c.predictor.pos_embedding = pe;
  c.predictor.visual_tokens = tokens;
  c.frameskip = 5;
  c.action = {2, 10, {0.1f, -0.2f}, {0.5f, 0.8f}, {-1.f, -1.f}, {1.f, 1.f}};
  c.proprio = {4, 10, {0.f, 0.f, 0.f, 0.f}, {1.f, 2.f, 1.f, 1.f}, {}, {}};
  c.alpha = 0.7f;
  return c;
}

// Trainer-initialized parameters, then perturbed so that no layer is near the identity.
void MakeParams(const io::ModelConfig& c, ParamStore* store) {
  torch::manual_seed(11);
  InitEncoder(c.encoder, store);
  InitWorldModelHeads(c, c.predictor_tokens(), store);
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < store->names().size(); ++i) {
    torch::Tensor t = store->tensors()[i];
    const bool norm_weight = store->names()[i].find("norm") != std::string::npos &&
                             store->names()[i].find("weight") != std::string::npos;
    if (norm_weight || store->names()[i].find("net.0.weight") != std::string::npos) {
      t.copy_(1.0 + 0.2 * torch::randn_like(t));
    } else {
      t.add_(0.15 * torch::randn_like(t));
    }
  }
}

void ExpectClose(const torch::Tensor& ref, const std::vector<float>& got, const std::string& what) {
  torch::Tensor r = ref.detach().to(torch::kFloat32).contiguous().flatten();
  ASSERT_EQ(r.numel(), static_cast<int64_t>(got.size())) << what;
  torch::Tensor g = FromFloats(got.data(), {static_cast<int64_t>(got.size())});
  torch::Tensor tol = 1e-4 * torch::clamp_min(r.abs(), 1.0);
  torch::Tensor err = (r - g).abs();
  EXPECT_TRUE((err <= tol).all().item<bool>()) << what << ": max abs error " << err.max().item<double>()
                                               << " (ref max " << r.abs().max().item<double>() << ")";
}

class ExportParity : public ::testing::TestWithParam<std::tuple<io::PosEmbedding, io::VisualTokens>> {
 protected:
  void SetUp() override {
    config_ = TinyConfig(std::get<0>(GetParam()), std::get<1>(GetParam()));
    MakeParams(config_, &store_);
    std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::replace(name.begin(), name.end(), '/', '_');
    dir_ = (std::filesystem::temp_directory_path() /
            ("sparseplan_parity_" + std::to_string(::getpid()) + "_" + name))
               .string();
    ASSERT_TRUE(ExportBundle(store_, config_, dir_).ok());
    auto model = WorldModel::Load(dir_);
    ASSERT_TRUE(model.ok()) << model.status();
    model_ = std::move(*model);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  io::ModelConfig config_;
  ParamStore store_;
  std::string dir_;
  std::unique_ptr<WorldModel> model_;
  ComputePool pool_{2};
};

TEST_P(ExportParity, EncoderMatchesAtModelSizeAndResized) {
  for (int size : {32, 40}) {
    torch::manual_seed(size);
    torch::Tensor pixels = torch::randint(0, 256, {3, size, size, 3}, torch::kUInt8);
    std::vector<const uint8_t*> ptrs;
    std::vector<ImageView> views;
    for (int i = 0; i < 3; ++i) {
      ptrs.push_back(pixels[i].data_ptr<uint8_t>());
      views.push_back({ptrs.back(), size, size, 3, 0});
    }
    EncodedFrames ref =
        EncodeImages(store_, config_.encoder, FramesToTensor(ptrs.data(), 3, size, config_.encoder));
    EncoderOutput out;
    ASSERT_TRUE(model_->encoder().Encode(views, pool_, &out).ok());
    ExpectClose(ref.patches, out.patch_tokens, "patch tokens at " + std::to_string(size) + " px");
    ExpectClose(ref.cls, out.cls, "cls at " + std::to_string(size) + " px");
  }
}

TEST_P(ExportParity, PredictorMatchesForEveryWindowSubsetAndMask) {
  const int P = config_.predictor_tokens(), D = config_.token_width();
  for (int frames = 1; frames <= 3; ++frames) {
    for (int kept : {P, (P + 1) / 2}) {
      for (bool grouped : {false, true}) {
        if (grouped && kept < 2) continue;
        std::vector<int32_t> subset;
        for (int i = 0; i < P && static_cast<int>(subset.size()) < kept; i += (kept == P ? 1 : 2))
          subset.push_back(i);
        kept = static_cast<int>(subset.size());
        std::vector<int32_t> groups;
        if (grouped) groups = SampleTwoGroups(kept, 100 + frames);
        torch::manual_seed(frames * 10 + kept);
        torch::Tensor tokens = torch::randn({1, frames * kept, D});
        torch::Tensor index = torch::tensor(std::vector<int64_t>(subset.begin(), subset.end()), torch::kLong);
        torch::Tensor ref =
            PredictorForward(store_, config_, P, tokens, frames, index, AttentionMask(frames, kept, groups));
        std::vector<float> buf = ToFloats(tokens);
        PredictorSample sample{0, frames, kept, subset.data(), grouped ? groups.data() : nullptr};
        ASSERT_TRUE(model_->predictor().Validate({&sample, 1}, frames * kept).ok());
        PredictorScratch scratch;
        model_->predictor().Forward({&sample, 1}, buf.data(), frames * kept, scratch, pool_);
        ExpectClose(ref, buf,
                    "predictor frames " + std::to_string(frames) + " kept " + std::to_string(kept) +
                        (grouped ? " grouped" : ""));
      }
    }
  }
}

TEST_P(ExportParity, RolloutCostsAndFinalTokensMatch) {
  const int P = config_.predictor_tokens(), E = config_.encoder.width, K = 4, H = 5,
            A = config_.step_action_dim();
  for (int F0 = 1; F0 <= 3; ++F0) {
    for (int kept : {P, (P + 1) / 2}) {
      torch::manual_seed(F0 * 7 + kept);
      torch::Tensor hv = torch::randn({F0, P, E}), hp = torch::randn({F0, 4}),
                    ha = torch::randn({std::max(0, F0 - 1), A});
      torch::Tensor gv = torch::randn({P, E}), gp = torch::randn({4}), cand = torch::randn({K, H, A});
      std::vector<int32_t> subset;
      for (int i = P - 1; i >= 0 && static_cast<int>(subset.size()) < kept; i -= (kept == P ? 1 : 2))
        subset.push_back(i);
      std::sort(subset.begin(), subset.end());
      torch::Tensor index = torch::tensor(std::vector<int64_t>(subset.begin(), subset.end()), torch::kLong);
      RolloutResult ref = Rollout(store_, config_, P, hv, hp, ha, gv, gp, index, cand, config_.alpha);

      std::vector<float> hv_b = ToFloats(hv), hp_b = ToFloats(hp), ha_b = ToFloats(ha), gv_b = ToFloats(gv),
                         gp_b = ToFloats(gp), cand_b = ToFloats(cand);
      std::vector<float> costs(K),
          final_tokens(static_cast<size_t>(K) * subset.size() * config_.token_width());
      RolloutProblem p;
      p.context.history_frames = F0;
      p.context.history_visual = hv_b.data();
      p.context.history_proprio = hp_b.data();
      p.context.history_actions = F0 > 1 ? ha_b.data() : nullptr;
      p.context.goal_visual = gv_b.data();
      p.context.goal_proprio = gp_b.data();
      p.context.subset = subset;
      p.num_candidates = K;
      p.horizon = H;
      p.candidates = cand_b.data();
      p.costs = costs.data();
      p.final_tokens = final_tokens.data();
      ASSERT_TRUE(ValidateRolloutProblem(*model_, p).ok()) << ValidateRolloutProblem(*model_, p);
      RolloutScratch scratch;
      RunRollouts(*model_, {&p, 1}, scratch, pool_);
      const std::string what = "rollout F0 " + std::to_string(F0) + " kept " + std::to_string(kept);
      ExpectClose(ref.costs, costs, what + " costs");
      ExpectClose(ref.final_tokens, final_tokens, what + " final tokens");
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Variants, ExportParity,
    ::testing::Values(std::tuple{io::PosEmbedding::kSpatioTemporal, io::VisualTokens::kPatch},
                      std::tuple{io::PosEmbedding::kFrame, io::VisualTokens::kPatch},
                      std::tuple{io::PosEmbedding::kSpatioTemporal, io::VisualTokens::kCls}));

TEST(ExportBundle, RefusesParametersTheEngineWouldReject) {
  io::ModelConfig c = TinyConfig(io::PosEmbedding::kSpatioTemporal, io::VisualTokens::kPatch);
  ParamStore store;
  MakeParams(c, &store);
  c.predictor.depth = 3;  // the store has 2 layers: the engine must reject the export
  const std::string dir = (std::filesystem::temp_directory_path() / "sparseplan_parity_bad").string();
  absl::Status s = ExportBundle(store, c, dir);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(std::string(s.message()).find("predictor.transformer.layers.2"), std::string::npos) << s;
  std::filesystem::remove_all(dir);
}

// The trainer's multi-step loss (PredictorLoss with rollout R) scores the frames the engine's rollout
// predicts: its last term, R * L(R) - (R - 1) * L(R - 1) on the same windows, is the MSE between
// Rollout's final tokens (history of num_hist real frames, the windows' actions as the candidate) and the
// real frame num_hist + R - 1.
TEST(PredictorLoss, RolloutTermsScoreTheEngineRolloutsPredictions) {
  const io::ModelConfig c = TinyConfig(io::PosEmbedding::kSpatioTemporal, io::VisualTokens::kPatch);
  ParamStore store;
  MakeParams(c, &store);
  const int P = c.predictor_tokens(), nh = c.predictor.num_hist, R = 3;
  const int64_t B = 4, E = c.encoder.width, keep = E + c.proprio.emb_dim;
  torch::manual_seed(5);
  WindowBatch w{torch::randn({B, nh + R, P, E}), torch::randn({B, nh + R, c.proprio.dim}),
                torch::randn({B, nh + R, c.step_action_dim()})};
  WindowBatch shorter{w.visual.slice(1, 0, nh + R - 1), w.proprio.slice(1, 0, nh + R - 1),
                      w.actions.slice(1, 0, nh + R - 1)};
  const torch::Tensor mask = AttentionMask(nh, P);
  torch::NoGradGuard no_grad;
  const double last_term =
      R * PredictorLoss(store, c, P, w, mask, 0, false, R).item<double>() -
      (R - 1) * PredictorLoss(store, c, P, shorter, mask, 0, false, R - 1).item<double>();
  const torch::Tensor real =
      MakeTokens(store, w.visual, w.proprio, w.actions).select(1, nh + R - 1).slice(-1, 0, keep);
  double sum = 0;
  for (int64_t b = 0; b < B; ++b) {
    RolloutResult r = Rollout(store, c, P, w.visual[b].slice(0, 0, nh), w.proprio[b].slice(0, 0, nh),
                              w.actions[b].slice(0, 0, nh - 1), torch::zeros({P, E}),
                              torch::zeros({c.proprio.dim}), torch::arange(P, torch::kLong),
                              w.actions[b].slice(0, nh - 1, nh - 1 + R).unsqueeze(0), c.alpha);
    sum += (r.final_tokens[0].slice(-1, 0, keep) - real[b]).pow(2).mean().item<double>();
  }
  const double reference = sum / B;
  EXPECT_NEAR(last_term, reference, 1e-4 * std::max(1.0, reference)) << "rollout term vs engine rollout";
  // And rollout 1 is the teacher-forced loss alone: a loss that ignored the rollout would make these equal.
  EXPECT_GT(std::abs(last_term - PredictorLoss(store, c, P, shorter, mask, 0, false, 1).item<double>()),
            1e-6);
}

// change_weight: the teacher-forced term is the weighted mean sum(w * err^2) / (sum(w) * D) with
// w = 1 + change_weight on the tokens whose squared change from the previous frame exceeds 1% of the
// target's squared norm; weight 0 is plain MSE. Checked against a loop over the tokens.
TEST(PredictorLoss, ChangeWeightWeighsTheTokensThatChange) {
  const io::ModelConfig c = TinyConfig(io::PosEmbedding::kSpatioTemporal, io::VisualTokens::kPatch);
  ParamStore store;
  MakeParams(c, &store);
  const int P = c.predictor_tokens(), nh = c.predictor.num_hist;
  const int64_t B = 2, E = c.encoder.width, keep = E + c.proprio.emb_dim;
  torch::manual_seed(9);
  // Frames that repeat, except that patch 1 moves in every frame (and the proprio drifts slightly).
  torch::Tensor visual = torch::randn({B, 1, P, E}).repeat({1, nh + 1, 1, 1});
  visual.select(2, 1).copy_(torch::randn({B, nh + 1, E}));
  torch::Tensor proprio = torch::randn({B, 1, c.proprio.dim}).repeat({1, nh + 1, 1});
  const WindowBatch w{visual, proprio, torch::randn({B, nh + 1, c.step_action_dim()})};
  const torch::Tensor mask = AttentionMask(nh, P);
  torch::NoGradGuard no_grad;
  const double plain = PredictorLoss(store, c, P, w, mask, 0, false, 1).item<double>();
  EXPECT_DOUBLE_EQ(PredictorLoss(store, c, P, w, mask, 0, false, 1, 0.0).item<double>(), plain);

  const torch::Tensor tokens = MakeTokens(store, w.visual, w.proprio, w.actions);  // (B, nh + 1, S, D)
  const int64_t S = tokens.size(2);
  const torch::Tensor out = PredictorForward(store, c, P, tokens.slice(1, 0, nh).reshape({B, nh * S, -1}), nh,
                                             torch::arange(S, torch::kLong), mask, 0, false)
                                .view({B, nh, S, -1})
                                .slice(-1, 0, keep);
  const double weight = 7;
  double num = 0, den = 0;
  int changed_tokens = 0;
  for (int64_t b = 0; b < B; ++b) {
    for (int f = 0; f < nh; ++f) {
      for (int64_t t = 0; t < S; ++t) {
        const torch::Tensor target = tokens[b][f + 1][t].slice(0, 0, keep);
        const torch::Tensor before = tokens[b][f][t].slice(0, 0, keep);
        const bool changed =
            (target - before).pow(2).sum().item<double>() > 0.01 * target.pow(2).sum().item<double>();
        changed_tokens += changed;
        const double wt = changed ? 1 + weight : 1;
        num += wt * (out[b][f][t] - target).pow(2).sum().item<double>();
        den += wt * keep;
      }
    }
  }
  EXPECT_GE(changed_tokens, B * nh);  // patch 1 at least, in every frame
  EXPECT_LT(changed_tokens, B * nh * S / 2);
  const double weighted = PredictorLoss(store, c, P, w, mask, 0, false, 1, weight).item<double>();
  EXPECT_NEAR(weighted, num / den, 1e-5 * std::max(1.0, num / den));
  EXPECT_GT(std::abs(weighted - plain), 1e-6);  // the weights matter here
}

}  // namespace
}  // namespace sparseplan::train
