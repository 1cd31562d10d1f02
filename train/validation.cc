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

absl::StatusOr<std::vector<ValidationRow>> ValidateBundle(const std::string& bundle_dir, const FeatureCache& cache,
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
  const WindowIndex val = MakeWindowIndex(cache.lengths, nh, fs, FirstValidationEpisode(episodes, o.val_fraction),
                                          episodes);
  if (val.starts.empty()) return absl::InvalidArgumentError("validation: no held-out windows");
  torch::NoGradGuard no_grad;
  std::vector<ValidationRow> rows;
  for (double ratio : o.drop_ratios) {
    if (cls && ratio > 0) continue;
    const int kept = std::max(1, static_cast<int>(std::lround((1.0 - ratio) * P)));
    std::mt19937_64 rng(o.seed);
    double err = 0, copy = 0, norm = 0, ch_err = 0, ch_copy = 0, ch_norm = 0, ch_count = 0, count = 0;
    for (int64_t done = 0; done < o.windows; done += o.batch) {
      const int64_t B = std::min<int64_t>(o.batch, o.windows - done);
      std::vector<int64_t> starts(B);
      for (auto& s : starts) s = val.starts[rng() % val.starts.size()];
      std::vector<int64_t> perm(P);
      for (int i = 0; i < P; ++i) perm[i] = i;
      std::shuffle(perm.begin(), perm.end(), rng);
      std::vector<int64_t> subset(perm.begin(), perm.begin() + kept);
      std::sort(subset.begin(), subset.end());
      torch::Tensor index = torch::tensor(subset, torch::kLong);
      WindowBatch w = GatherWindows(cache, config, starts, nh, fs, cls);
      torch::Tensor visual = w.visual.index_select(2, index);  // (B, nh + 1, S, E)
      torch::Tensor tokens = MakeTokens(store, visual, w.proprio, w.actions);
      torch::Tensor in = tokens.slice(1, 0, nh).reshape({B, nh * kept, -1});
      torch::Tensor out = PredictorForward(store, config, P, in, nh, index, AttentionMask(nh, kept));
      torch::Tensor pred = out.view({B, nh, kept, -1}).slice(-1, 0, E);
      torch::Tensor target = visual.slice(1, 1);
      torch::Tensor pred_sq = (pred - target).pow(2).sum(-1);                 // (B, nh, S)
      torch::Tensor copy_sq = (visual.slice(1, 0, nh) - target).pow(2).sum(-1);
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
    rows.push_back({ratio, kept, err / norm, copy / norm, ch_norm > 0 ? ch_err / ch_norm : 0.0,
                    ch_norm > 0 ? ch_copy / ch_norm : 0.0, count > 0 ? ch_count / count : 0.0});
  }
  return rows;
}

}  // namespace sparseplan::train
