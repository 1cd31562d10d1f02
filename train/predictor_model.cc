#include "train/predictor_model.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "train/grouped_mask.h"
#include "train/vit_model.h"

namespace sparseplan::train {
namespace F = torch::nn::functional;

void InitWorldModelHeads(const io::ModelConfig& c, int P, ParamStore* store) {
  const int D = c.token_width(), inner = c.predictor.inner(), mlp = c.predictor.mlp_width;
  const int rows = c.predictor.pos_embedding == io::PosEmbedding::kSpatioTemporal ? c.predictor.num_hist * P
                                                                                  : c.predictor.num_hist;
  store->Add("predictor.pos_embedding", TruncNormal({1, rows, D}, 0.02));
  for (int i = 0; i < c.predictor.depth; ++i) {
    const std::string p = absl::StrCat("predictor.transformer.layers.", i, ".");
    store->Add(p + "0.norm.weight", torch::ones({D}));
    store->Add(p + "0.norm.bias", torch::zeros({D}));
    store->Add(p + "0.to_qkv.weight", TruncNormal({3 * inner, D}, 0.02));
    store->Add(p + "0.to_out.0.weight", TruncNormal({D, inner}, 0.02));
    store->Add(p + "0.to_out.0.bias", torch::zeros({D}));
    store->Add(p + "1.net.0.weight", torch::ones({D}));
    store->Add(p + "1.net.0.bias", torch::zeros({D}));
    store->Add(p + "1.net.1.weight", TruncNormal({mlp, D}, 0.02));
    store->Add(p + "1.net.1.bias", torch::zeros({mlp}));
    store->Add(p + "1.net.4.weight", TruncNormal({D, mlp}, 0.02));
    store->Add(p + "1.net.4.bias", torch::zeros({D}));
  }
  store->Add("predictor.transformer.norm.weight", torch::ones({D}));
  store->Add("predictor.transformer.norm.bias", torch::zeros({D}));
  const int ain = c.step_action_dim(), pin = c.proprio.dim;
  // Conv1d's default init: uniform(-1/sqrt(in), 1/sqrt(in)).
  store->Add(
      "action_encoder.patch_embed.weight",
      torch::rand({c.action.emb_dim, ain, 1}).mul_(2.0).sub_(1.0).div_(std::sqrt(static_cast<double>(ain))));
  store->Add("action_encoder.patch_embed.bias", torch::zeros({c.action.emb_dim}));
  store->Add(
      "proprio_encoder.patch_embed.weight",
      torch::rand({c.proprio.emb_dim, pin, 1}).mul_(2.0).sub_(1.0).div_(std::sqrt(static_cast<double>(pin))));
  store->Add("proprio_encoder.patch_embed.bias", torch::zeros({c.proprio.emb_dim}));
}

torch::Tensor EmbedVector(const ParamStore& s, const std::string& name, const torch::Tensor& x) {
  return F::linear(x, s.at(name + ".patch_embed.weight").squeeze(-1), s.at(name + ".patch_embed.bias"));
}

torch::Tensor MakeTokens(const ParamStore& s, const torch::Tensor& visual, const torch::Tensor& proprio,
                         const torch::Tensor& actions) {
  const int64_t B = visual.size(0), Fr = visual.size(1), S = visual.size(2);
  torch::Tensor pe = EmbedVector(s, "proprio_encoder", proprio);  // (B, F, 10)
  torch::Tensor ae = EmbedVector(s, "action_encoder", actions);
  pe = pe.unsqueeze(2).expand({B, Fr, S, pe.size(-1)});
  ae = ae.unsqueeze(2).expand({B, Fr, S, ae.size(-1)});
  return torch::cat({visual.to(pe.scalar_type()), pe, ae}, -1);
}

torch::Tensor PredictorForward(const ParamStore& s, const io::ModelConfig& c, int P,
                               const torch::Tensor& tokens, int frames, const torch::Tensor& patch_index,
                               const torch::Tensor& allowed, double dropout, bool training) {
  const int64_t D = c.token_width();
  const int64_t S = tokens.size(1) / frames;
  const torch::Tensor& pos = s.at("predictor.pos_embedding").squeeze(0);  // (rows, D)
  torch::Tensor rows;
  if (c.predictor.pos_embedding == io::PosEmbedding::kSpatioTemporal) {
    rows = (torch::arange(frames, torch::kLong).unsqueeze(1) * P + patch_index.unsqueeze(0)).flatten();
  } else {
    rows = torch::arange(frames, torch::kLong).repeat_interleave(S);
  }
  torch::Tensor x = tokens + pos.index_select(0, rows).unsqueeze(0);
  const double eps = c.predictor.layer_norm_eps;
  for (int i = 0; i < c.predictor.depth; ++i) {
    const std::string p = absl::StrCat("predictor.transformer.layers.", i, ".");
    torch::Tensor h = torch::layer_norm(x, {D}, s.at(p + "0.norm.weight"), s.at(p + "0.norm.bias"), eps);
    h = MultiHeadAttention(h, s.at(p + "0.to_qkv.weight"), {}, c.predictor.heads, c.predictor.dim_head,
                           allowed);
    h = F::linear(h, s.at(p + "0.to_out.0.weight"), s.at(p + "0.to_out.0.bias"));
    x = x + F::dropout(h, F::DropoutFuncOptions().p(dropout).training(training));
    h = torch::layer_norm(x, {D}, s.at(p + "1.net.0.weight"), s.at(p + "1.net.0.bias"), eps);
    h = torch::gelu(F::linear(h, s.at(p + "1.net.1.weight"), s.at(p + "1.net.1.bias")));
    h = F::dropout(h, F::DropoutFuncOptions().p(dropout).training(training));
    h = F::linear(h, s.at(p + "1.net.4.weight"), s.at(p + "1.net.4.bias"));
    x = x + F::dropout(h, F::DropoutFuncOptions().p(dropout).training(training));
  }
  return torch::layer_norm(x, {D}, s.at("predictor.transformer.norm.weight"),
                           s.at("predictor.transformer.norm.bias"), eps);
}

RolloutResult Rollout(const ParamStore& s, const io::ModelConfig& c, int P,
                      const torch::Tensor& history_visual, const torch::Tensor& history_proprio,
                      const torch::Tensor& history_actions, const torch::Tensor& goal_visual,
                      const torch::Tensor& goal_proprio, const torch::Tensor& subset,
                      const torch::Tensor& candidates, double alpha) {
  torch::NoGradGuard no_grad;
  const int64_t K = candidates.size(0), H = candidates.size(1), F0 = history_visual.size(0),
                S = subset.size(0);
  const int64_t E = c.encoder.width, Pe = c.proprio.emb_dim, nh = c.predictor.num_hist;
  // History tokens (F0, S, D); the last observed frame's action slot is candidate step 0.
  torch::Tensor visual = history_visual.index_select(1, subset);
  torch::Tensor actions = torch::zeros({F0, c.step_action_dim()});
  if (F0 > 1) actions.slice(0, 0, F0 - 1).copy_(history_actions);
  torch::Tensor hist =
      MakeTokens(s, visual.unsqueeze(0), history_proprio.unsqueeze(0), actions.unsqueeze(0))[0];
  torch::Tensor window = hist.unsqueeze(0).repeat({K, 1, 1, 1});  // (K, F, S, D)
  const int64_t a0 = E + Pe;
  auto set_action = [&](torch::Tensor& frames, int64_t t) {
    torch::Tensor emb = EmbedVector(s, "action_encoder", candidates.select(1, t));  // (K, 10)
    frames.select(1, frames.size(1) - 1).slice(-1, a0).copy_(emb.unsqueeze(1).expand({K, S, emb.size(-1)}));
  };
  set_action(window, 0);
  torch::Tensor last;
  for (int64_t t = 0; t < H; ++t) {
    const int64_t Fw = std::min<int64_t>(nh, window.size(1));
    torch::Tensor in = window.slice(1, window.size(1) - Fw).reshape({K, Fw * S, -1});
    torch::Tensor out = PredictorForward(s, c, P, in, static_cast<int>(Fw), subset, AttentionMask(Fw, S));
    last = out.view({K, Fw, S, -1}).select(1, Fw - 1).clone();  // (K, S, D)
    torch::Tensor appended = last.unsqueeze(1);
    window = torch::cat({window.slice(1, std::max<int64_t>(0, window.size(1) + 1 - nh)), appended}, 1);
    if (t + 1 < H) set_action(window, t + 1);
  }
  torch::Tensor goal = goal_visual.index_select(0, subset);
  torch::Tensor visual_cost = (last.slice(-1, 0, E) - goal.unsqueeze(0)).pow(2).mean({1, 2});
  torch::Tensor goal_pe = EmbedVector(s, "proprio_encoder", goal_proprio);
  torch::Tensor proprio_cost =
      (last.select(1, 0).slice(-1, E, E + Pe) - goal_pe.unsqueeze(0)).pow(2).mean(-1);
  return {visual_cost + alpha * proprio_cost, last};
}

}  // namespace sparseplan::train
