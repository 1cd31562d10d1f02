#include "train/predictor_training.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "sim/env_registry.h"
#include "train/adamw.h"
#include "train/bundle_export.h"
#include "train/feature_cache.h"
#include "train/grouped_mask.h"
#include "train/predictor_model.h"
#include "train/progress.h"
#include "train/training_common.h"
#include "train/vit_model.h"

namespace sparseplan::train {

absl::StatusOr<AttentionMode> ParseAttentionMode(const std::string& name) {
  if (name == "grouped") return AttentionMode::kGrouped;
  if (name == "full") return AttentionMode::kFull;
  if (name == "cls") return AttentionMode::kCls;
  return absl::InvalidArgumentError(
      absl::StrCat("--mode: unknown '", name, "' (expected grouped, full or cls)"));
}

const char* AttentionModeName(AttentionMode mode) {
  switch (mode) {
    case AttentionMode::kGrouped:
      return "grouped";
    case AttentionMode::kFull:
      return "full";
    case AttentionMode::kCls:
      return "cls";
  }
  return "?";
}

int64_t FirstValidationEpisode(int64_t episodes, double val_fraction) {
  const int64_t held = std::clamp<int64_t>(std::llround(static_cast<double>(episodes) * val_fraction), 1,
                                           std::max<int64_t>(1, episodes - 1));
  return episodes - held;
}

namespace {

std::string CheckOptions(const PredictorTrainOptions& o) {
  std::vector<std::string> problems;
  if (o.cache_path.empty()) problems.push_back("--cache: required");
  if (o.encoder_dir.empty()) problems.push_back("--encoder: required");
  if (o.out_dir.empty()) problems.push_back("--out: required");
  for (auto [name, v] : {std::pair{"--steps", double(o.steps)},
                         {"--batch", double(o.batch)},
                         {"--lr", o.lr},
                         {"--depth", double(o.predictor.depth)},
                         {"--heads", double(o.predictor.heads)},
                         {"--dim-head", double(o.predictor.dim_head)},
                         {"--mlp", double(o.predictor.mlp_width)},
                         {"--num-hist", double(o.predictor.num_hist)},
                         {"--eval-every", double(o.eval_every)},
                         {"--checkpoint-every", double(o.checkpoint_every)}}) {
    if (std::string p = CheckPositive(name, v); !p.empty()) problems.push_back(p);
  }
  if (!(o.val_fraction > 0 && o.val_fraction < 1)) problems.push_back("--val-fraction: must be in (0, 1)");
  if (!(o.dropout >= 0 && o.dropout < 1)) problems.push_back("--dropout: must be in [0, 1)");
  if (o.frameskip < 0) problems.push_back("--frameskip: must be >= 0");
  if (o.rollout < 1 || o.rollout > 16) problems.push_back("--rollout: must be in [1, 16]");
  if (!(o.change_weight >= 0 && o.change_weight <= 1000))
    problems.push_back("--change-weight: must be in [0, 1000]");
  return absl::StrJoin(problems, "; ");
}

}  // namespace

namespace {

// The MSE of `predicted` against `target` (B, T, D), each token (B, T) weighted 1 + change_weight when it
// changed from `previous` (the validation's definition); plain MSE for change_weight 0.
torch::Tensor TokenLoss(const torch::Tensor& predicted, const torch::Tensor& target,
                        const torch::Tensor& previous, double change_weight) {
  const torch::Tensor p = predicted.to(torch::kFloat32), t = target.to(torch::kFloat32);
  if (change_weight <= 0) return torch::mse_loss(p, t);
  torch::Tensor changed;
  {
    torch::NoGradGuard no_grad;
    const torch::Tensor change = (t - previous.to(torch::kFloat32)).pow(2).sum(-1);
    changed = (change > 0.01 * t.pow(2).sum(-1)).to(torch::kFloat32);
  }
  const torch::Tensor weight = 1.0 + change_weight * changed;  // (B, T)
  return ((p - t).pow(2).sum(-1) * weight).sum() / (weight.sum() * t.size(-1));
}

}  // namespace

torch::Tensor PredictorLoss(const ParamStore& s, const io::ModelConfig& c, int P, const WindowBatch& w,
                            const torch::Tensor& allowed, double dropout, bool training, int rollout,
                            double change_weight) {
  const int nh = c.predictor.num_hist;
  const int64_t B = w.visual.size(0), S = w.visual.size(2), keep = c.encoder.width + c.proprio.emb_dim;
  torch::Tensor tokens = MakeTokens(s, w.visual, w.proprio, w.actions);  // (B, nh + rollout, S, D)
  torch::Tensor window = tokens.slice(1, 0, nh);
  torch::Tensor target = tokens.slice(1, 1, nh + 1).reshape({B, nh * S, -1}).slice(-1, 0, keep).detach();
  torch::Tensor index = torch::arange(S, torch::kLong);
  torch::Tensor out =
      PredictorForward(s, c, P, window.reshape({B, nh * S, -1}), nh, index, allowed, dropout, training);
  // The frame each target follows, for the changed-token weights.
  const torch::Tensor previous = tokens.slice(1, 0, nh).reshape({B, nh * S, -1}).slice(-1, 0, keep).detach();
  torch::Tensor loss = TokenLoss(out.slice(-1, 0, keep), target, previous, change_weight);
  for (int r = 1; r < rollout; ++r) {
    const int64_t f = nh + r - 1;  // the frame just predicted
    torch::Tensor predicted = out.view({B, nh, S, -1}).select(1, nh - 1).slice(-1, 0, keep);
    torch::Tensor next =
        torch::cat({predicted.to(tokens.scalar_type()), tokens.select(1, f).slice(-1, keep)}, -1);
    window = torch::cat({window.slice(1, 1), next.unsqueeze(1)}, 1);
    out = PredictorForward(s, c, P, window.reshape({B, nh * S, -1}), nh, index, allowed, dropout, training);
    torch::Tensor last = out.view({B, nh, S, -1}).select(1, nh - 1).slice(-1, 0, keep);
    loss = loss + TokenLoss(last, tokens.select(1, f + 1).slice(-1, 0, keep).detach(),
                            tokens.select(1, f).slice(-1, 0, keep).detach(), change_weight);
  }
  return loss / rollout;
}

absl::StatusOr<TrainSummary> TrainPredictor(const PredictorTrainOptions& o) {
  if (std::string p = CheckOptions(o); !p.empty()) return absl::InvalidArgumentError(p);
  auto cache = LoadFeatureCache(o.cache_path);
  if (!cache.ok()) return cache.status();
  io::ModelConfig config;
  ParamStore store;
  if (auto s = LoadEncoderRun(o.encoder_dir, &config, &store); !s.ok()) return s;
  if (io::ModelConfigToJson(config) != io::ModelConfigToJson(cache->encoder_config)) {
    return absl::FailedPreconditionError(
        absl::StrCat(o.cache_path, ": made with another encoder than ", o.encoder_dir));
  }
  store.SetTrainable("encoder.", false);
  const bool cls = o.mode == AttentionMode::kCls;
  config.name = o.name;
  config.predictor = o.predictor;
  config.predictor.visual_tokens = cls ? io::VisualTokens::kCls : io::VisualTokens::kPatch;
  config.frameskip = o.frameskip > 0 ? o.frameskip : cache->dataset.frameskip;
  config.alpha = o.alpha;
  {
    sim::EnvOptions env_options;
    env_options.render = false;
    env_options.image_size = cache->dataset.image_size;
    env_options.variant = cache->dataset.variant;
    auto env = sim::MakeEnv(cache->dataset.env, env_options);
    if (!env.ok()) return env.status();
    const sim::ActionBounds bounds = (*env)->action_bounds();
    config.action.low.assign(bounds.low.begin(), bounds.low.end());
    config.action.high.assign(bounds.high.begin(), bounds.high.end());
  }
  const int P = config.predictor_tokens(), nh = config.predictor.num_hist, fs = config.frameskip;
  if (o.mode == AttentionMode::kGrouped && P < 2)
    return absl::InvalidArgumentError("--mode grouped: needs >= 2 patches");

  const int64_t episodes = static_cast<int64_t>(cache->lengths.size());
  const int64_t first_val = FirstValidationEpisode(episodes, o.val_fraction);
  const int R = o.rollout, span = nh + R - 1;  // windows of span + 1 frames
  const WindowIndex train_windows = MakeWindowIndex(cache->lengths, span, fs, 0, first_val);
  const WindowIndex val_windows = MakeWindowIndex(cache->lengths, nh, fs, first_val, episodes);
  const WindowIndex val_rollout_windows = MakeWindowIndex(cache->lengths, span, fs, first_val, episodes);
  if (train_windows.starts.empty() || val_rollout_windows.starts.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(o.cache_path, ": episodes too short for windows of ",
                                                   span + 1, " frames every ", fs,
                                                   " steps (or too few episodes to hold out)"));
  }
  std::filesystem::create_directories(o.out_dir);
  const std::string config_text = absl::StrCat(
      io::ModelConfigToJson(config),
      absl::StrFormat(
          " mode %s steps %d batch %d lr %g warmup %d wd %g dropout %g val %g seed %d bf16 %d cache %s",
          AttentionModeName(o.mode), o.steps, o.batch, o.lr, o.warmup, o.weight_decay, o.dropout,
          o.val_fraction, o.seed, o.bf16, o.cache_path),
      o.init_bundle.empty() ? "" : absl::StrCat(" init ", o.init_bundle),
      R == 1 ? "" : absl::StrCat(" rollout ", R),
      o.change_weight > 0 ? absl::StrCat(" change_weight ", o.change_weight) : "");
  SeedStep(o.seed, -1);
  InitWorldModelHeads(config, P, &store);
  AdamW optimizer(store, {"predictor.", "action_encoder.", "proprio_encoder."},
                  {.weight_decay = o.weight_decay});
  const std::string checkpoint = o.out_dir + "/checkpoint.safetensors";
  int64_t step = 0;
  if (!o.init_bundle.empty() && !std::filesystem::exists(checkpoint)) {
    // A bundle folder, or a run's checkpoint file (its "param/" tensors), e.g. one taken mid-run.
    const bool from_checkpoint = std::filesystem::is_regular_file(o.init_bundle);
    const std::string weights = from_checkpoint ? o.init_bundle : o.init_bundle + "/weights.safetensors";
    std::map<std::string, torch::Tensor> init;
    if (auto s = ReadTensors(weights, &init); !s.ok()) return s;
    if (from_checkpoint) init = CheckpointParams(init);
    for (const char* prefix : {"predictor.", "action_encoder.", "proprio_encoder."}) {
      if (auto s = store.Assign(init, prefix, weights); !s.ok()) return s;
    }
  }
  if (auto s = MaybeResume(checkpoint, config_text, &store, &optimizer, &step); !s.ok()) return s;

  Progress progress(absl::StrCat("predictor/", AttentionModeName(o.mode)), o.steps, step,
                    o.out_dir + "/train.log");
  progress.Note(absl::StrFormat(
      "predictor (%s) on %s: %d train / %d held-out windows, %d trainable params, from step %d",
      AttentionModeName(o.mode), o.cache_path, train_windows.starts.size(), val_windows.starts.size(),
      store.NumElements("predictor.") + store.NumElements("action_encoder.") +
          store.NumElements("proprio_encoder."),
      step));
  const torch::Tensor full_mask = AttentionMask(nh, P);
  // Held-out loss over `rollout` terms (1: teacher-forced, comparable across runs), full attention mask.
  auto held_out_loss = [&](const WindowIndex& windows, int rollout) {
    torch::NoGradGuard no_grad;
    std::mt19937_64 rng(o.seed ^ 0x5eed);
    double sum = 0;
    const int batches = 8;
    for (int b = 0; b < batches; ++b) {
      std::vector<int64_t> rows(o.batch);
      for (auto& r : rows) r = windows.starts[rng() % windows.starts.size()];
      const WindowBatch w = GatherWindows(*cache, config, rows, nh + rollout - 1, fs, cls);
      sum += PredictorLoss(store, config, P, w, full_mask, 0, false, rollout).item<double>();
    }
    return sum / batches;
  };
  std::vector<int64_t> rows(o.batch);
  const int64_t end = o.stop_after > 0 ? std::min(o.steps, step + o.stop_after) : o.steps;
  LossTrack track(step, end);
  TrainSummary summary;
  while (step < end) {
    std::mt19937_64 rng(SeedStep(o.seed, step));
    for (auto& r : rows) r = train_windows.starts[rng() % train_windows.starts.size()];
    const WindowBatch batch = GatherWindows(*cache, config, rows, span, fs, cls);
    const torch::Tensor mask =
        o.mode == AttentionMode::kGrouped ? AttentionMask(nh, P, SampleTwoGroups(P, rng())) : full_mask;
    torch::Tensor loss;
    {
      Bf16Autocast autocast(o.bf16);
      loss = PredictorLoss(store, config, P, batch, mask, o.dropout, true, R, o.change_weight);
    }
    optimizer.ZeroGrad();
    loss.backward();
    optimizer.Step(WarmupCosine(step, o.steps, o.warmup, o.lr));
    ++step;
    const double value = loss.item<double>();
    if (!std::isfinite(value)) {
      return absl::InternalError(
          absl::StrCat("predictor: loss is not finite at step ", step, " (lower --lr)"));
    }
    progress.Update(step, value, static_cast<int64_t>(o.batch) * nh * P);
    track.Add(step, value);
    if (step % o.eval_every == 0 || step == o.steps) {
      const double held = held_out_loss(val_windows, 1);
      if (summary.held_out_first < 0) summary.held_out_first = held;
      summary.held_out_last = held;
      const std::string rolled = R == 1 ? ""
                                        : absl::StrFormat(", held-out %d-step rollout loss %.6f", R,
                                                          held_out_loss(val_rollout_windows, R));
      progress.Note(
          absl::StrFormat("predictor/%s step %d: train loss %.6f, held-out loss %.6f (full attention)%s",
                          AttentionModeName(o.mode), step, value, held, rolled));
    }
    if (step % o.checkpoint_every == 0 || step == end) {
      if (auto s = SaveCheckpoint(checkpoint, store, optimizer, step, {{"config", config_text}}); !s.ok())
        return s;
    }
  }
  track.Fill(&summary);
  summary.seconds = progress.Elapsed();
  if (step < o.steps) return summary;  // stopped early: checkpointed, nothing exported
  if (auto s = ExportBundle(store, config, o.out_dir + "/bundle"); !s.ok()) return s;
  progress.Note(absl::StrFormat("predictor/%s: done, %d steps in %s, bundle in %s/bundle",
                                AttentionModeName(o.mode), o.steps, FormatDuration(progress.Elapsed()),
                                o.out_dir));
  return summary;
}

}  // namespace sparseplan::train
