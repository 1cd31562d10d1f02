#include "train/validation.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "absl/strings/str_cat.h"
#include "train/bundle_export.h"
#include "train/grouped_mask.h"
#include "train/predictor_model.h"
#include "train/predictor_training.h"

namespace sparseplan::train {
namespace {

// `kept` of P patch indices drawn at random, ascending (the same subset in every frame of a batch).
torch::Tensor RandomSubset(int P, int kept, std::mt19937_64& rng) {
  std::vector<int64_t> perm(P);
  for (int i = 0; i < P; ++i) perm[i] = i;
  std::shuffle(perm.begin(), perm.end(), rng);
  std::vector<int64_t> subset(perm.begin(), perm.begin() + kept);
  std::sort(subset.begin(), subset.end());
  return torch::tensor(subset, torch::kLong);
}

// Squared-error sums of a prediction and of the copy baseline (the previous frame) against the target
// frame, over all tokens and over the changing ones (copy error above 1% of the target token's energy).
struct ErrorSums {
  double err = 0, copy = 0, norm = 0, ch_err = 0, ch_copy = 0, ch_norm = 0, ch_count = 0, count = 0;

  // pred, previous, target: tokens (..., E) of the same shape.
  void Add(const torch::Tensor& pred, const torch::Tensor& previous, const torch::Tensor& target) {
    torch::Tensor pred_sq = (pred - target).pow(2).sum(-1);
    torch::Tensor copy_sq = (previous - target).pow(2).sum(-1);
    torch::Tensor target_sq = target.pow(2).sum(-1);
    torch::Tensor changed = (copy_sq > 0.01 * target_sq).to(torch::kFloat32);
    err += pred_sq.sum().item<double>();
    copy += copy_sq.sum().item<double>();
    norm += target_sq.sum().item<double>();
    ch_err += (pred_sq * changed).sum().item<double>();
    ch_copy += (copy_sq * changed).sum().item<double>();
    ch_norm += (target_sq * changed).sum().item<double>();
    ch_count += changed.sum().item<double>();
    count += static_cast<double>(changed.numel());
  }
  double changed_error() const { return ch_norm > 0 ? ch_err / ch_norm : 0.0; }
  double changed_copy() const { return ch_norm > 0 ? ch_copy / ch_norm : 0.0; }
};

}  // namespace

absl::StatusOr<std::vector<ValidationRow>> ValidateBundle(const std::string& bundle_dir,
                                                          const FeatureCache& cache,
                                                          const ValidationOptions& o) {
  io::ModelConfig config;
  ParamStore store;
  if (auto s = LoadBundleParams(bundle_dir, &config, &store); !s.ok()) return s;
  if (config.encoder.width != cache.visual.size(2) || config.num_patches() != cache.visual.size(1)) {
    return absl::FailedPreconditionError(
        absl::StrCat(bundle_dir, ": its encoder does not match the feature cache (token shape)"));
  }
  const bool cls = config.cls_tokens();
  const int P = config.predictor_tokens(), nh = config.predictor.num_hist, fs = config.frameskip;
  const int64_t E = config.encoder.width;
  const int64_t episodes = static_cast<int64_t>(cache.lengths.size());
  const WindowIndex val =
      MakeWindowIndex(cache.lengths, nh, fs, FirstValidationEpisode(episodes, o.val_fraction), episodes);
  if (val.starts.empty()) return absl::InvalidArgumentError("validation: no held-out windows");
  const int H = std::max(0, o.rollout_steps);
  const WindowIndex val_open = MakeWindowIndex(cache.lengths, nh + std::max(H, 1) - 1, fs,
                                               FirstValidationEpisode(episodes, o.val_fraction), episodes);
  if (H > 0 && val_open.starts.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("validation: no held-out windows of ", nh + H, " frames"));
  }
  const int64_t keep = E + config.proprio.emb_dim;
  torch::NoGradGuard no_grad;
  std::vector<ValidationRow> rows;
  for (double ratio : o.drop_ratios) {
    if (cls && ratio > 0) continue;
    const int kept = std::max(1, static_cast<int>(std::lround((1.0 - ratio) * P)));
    std::mt19937_64 rng(o.seed);
    ErrorSums next;
    for (int64_t done = 0; done < o.windows; done += o.batch) {
      const int64_t B = std::min<int64_t>(o.batch, o.windows - done);
      std::vector<int64_t> starts(B);
      for (auto& s : starts) s = val.starts[rng() % val.starts.size()];
      torch::Tensor index = RandomSubset(P, kept, rng);
      WindowBatch w = GatherWindows(cache, config, starts, nh, fs, cls);
      if (o.shuffle_actions) w.actions = w.actions.roll(1, 0);
      torch::Tensor visual = w.visual.index_select(2, index);  // (B, nh + 1, S, E)
      torch::Tensor tokens = MakeTokens(store, visual, w.proprio, w.actions);
      torch::Tensor in = tokens.slice(1, 0, nh).reshape({B, nh * kept, -1});
      torch::Tensor out = PredictorForward(store, config, P, in, nh, index, AttentionMask(nh, kept));
      torch::Tensor pred = out.view({B, nh, kept, -1}).slice(-1, 0, E);
      next.Add(pred, visual.slice(1, 0, nh), visual.slice(1, 1));
    }
    ValidationRow row{ratio,
                      kept,
                      next.err / next.norm,
                      next.copy / next.norm,
                      next.changed_error(),
                      next.changed_copy(),
                      next.count > 0 ? next.ch_count / next.count : 0.0};
    if (H > 0) {
      std::mt19937_64 open_rng(o.seed + 1);
      ErrorSums open;
      double p_err = 0, p_copy = 0, p_norm = 0;
      for (int64_t done = 0; done < o.windows; done += o.batch) {
        const int64_t B = std::min<int64_t>(o.batch, o.windows - done);
        std::vector<int64_t> starts(B);
        for (auto& s : starts) s = val_open.starts[open_rng() % val_open.starts.size()];
        torch::Tensor index = RandomSubset(P, kept, open_rng);
        WindowBatch w = GatherWindows(cache, config, starts, nh + H - 1, fs, cls);
        if (o.shuffle_actions) w.actions = w.actions.roll(1, 0);
        torch::Tensor visual = w.visual.index_select(2, index);  // (B, nh + H, S, E)
        torch::Tensor tokens = MakeTokens(store, visual, w.proprio, w.actions);
        torch::Tensor window = tokens.slice(1, 0, nh);
        const torch::Tensor mask = AttentionMask(nh, kept);
        torch::Tensor last;
        for (int t = 0; t < H; ++t) {
          torch::Tensor out =
              PredictorForward(store, config, P, window.reshape({B, nh * kept, -1}), nh, index, mask);
          last = out.view({B, nh, kept, -1}).select(1, nh - 1);
          if (t + 1 < H) {
            torch::Tensor next =
                torch::cat({last.slice(-1, 0, keep), tokens.select(1, nh + t).slice(-1, keep)}, -1);
            window = torch::cat({window.slice(1, 1), next.unsqueeze(1)}, 1);
          }
        }
        open.Add(last.slice(-1, 0, E), visual.select(1, nh - 1), visual.select(1, nh + H - 1));
        // The proprio embedding (what the objective's alpha term compares; first kept token, as the cost).
        torch::Tensor real_pe = tokens.select(1, nh + H - 1).select(1, 0).slice(-1, E, keep);
        p_err += (last.select(1, 0).slice(-1, E, keep) - real_pe).pow(2).sum().item<double>();
        p_copy +=
            (tokens.select(1, nh - 1).select(1, 0).slice(-1, E, keep) - real_pe).pow(2).sum().item<double>();
        p_norm += real_pe.pow(2).sum().item<double>();
      }
      row.rollout_error = open.err / open.norm;
      row.rollout_copy = open.copy / open.norm;
      row.rollout_changed_error = open.changed_error();
      row.rollout_changed_copy = open.changed_copy();
      row.rollout_proprio_error = p_norm > 0 ? p_err / p_norm : 0.0;
      row.rollout_proprio_copy = p_norm > 0 ? p_copy / p_norm : 0.0;
    }
    rows.push_back(row);
  }
  return rows;
}

}  // namespace sparseplan::train
