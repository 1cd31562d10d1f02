#include "bench/eval/model_planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "bench/eval/objective.h"
#include "core/model/embedders.h"
#include "core/model/preprocess.h"
#include "sim/random.h"

namespace sparseplan::eval {

absl::StatusOr<std::unique_ptr<ModelPlanner>> ModelPlanner::Create(const WorldModel& model,
                                                                   const MpcOptions& options, float alpha,
                                                                   ComputePool& pool) {
  if (absl::Status st = ValidateCemOptions(options.cem); !st.ok()) return st;
  std::unique_ptr<ModelPlanner> planner(new ModelPlanner(model, options, alpha, pool));
  return planner;
}

int ModelPlanner::history_frames() const { return model_.config().predictor.num_hist; }

absl::StatusOr<ModelPlanner::Encoded> ModelPlanner::Encode(const std::vector<uint8_t>& rgb) const {
  const int side = static_cast<int>(std::lround(std::sqrt(static_cast<double>(rgb.size() / 3))));
  if (side <= 0 || static_cast<size_t>(side) * side * 3 != rgb.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame: ", rgb.size(), " bytes is not a square RGB image"));
  }
  ImageView view{rgb.data(), side, side, 3, 0};
  EncoderOutput out;
  if (absl::Status st = model_.encoder().Encode(std::span<const ImageView>(&view, 1), pool_, &out);
      !st.ok()) {
    return st;
  }
  Encoded e;
  const int T = model_.predictor_tokens(), E = model_.visual_width(), P = model_.num_patches();
  const float* v = model_.PredictorVisual(out, 0);
  e.visual.assign(v, v + static_cast<size_t>(T) * E);
  e.attention.assign(P, 0.0f);
  const int heads = model_.config().encoder.heads;
  if (out.cls_attention.size() >= static_cast<size_t>(heads) * P) {
    for (int h = 0; h < heads; ++h)
      for (int p = 0; p < P; ++p) e.attention[p] += out.cls_attention[static_cast<size_t>(h) * P + p];
  }
  return e;
}

absl::StatusOr<const ModelPlanner::Encoded*> ModelPlanner::EncodeCached(const ObservedFrame& frame) {
  auto it = cache_.find(frame.id);
  if (it != cache_.end()) return &it->second;
  auto e = Encode(frame.rgb);
  if (!e.ok()) return e.status();
  // Keep only the frames a window can still use.
  while (cache_.size() >= static_cast<size_t>(history_frames()) + 1) cache_.erase(cache_.begin());
  return &cache_.emplace(frame.id, *std::move(e)).first->second;
}

std::vector<float> ModelPlanner::NormalizedProprio(const std::vector<double>& raw) const {
  return NormalizeRaw(model_.config().proprio, raw);
}

absl::Status ModelPlanner::StartEpisode(uint64_t episode_seed, const EpisodeGoal& goal) {
  if (goal.proprio.size() != static_cast<size_t>(model_.proprio_dim())) {
    return absl::InvalidArgumentError(absl::StrCat("goal proprio: ", goal.proprio.size(),
                                                   " values, the model expects ", model_.proprio_dim()));
  }
  MpcOptions options = options_;
  options.cem.seed = sim::MixSeed(options_.cem.seed, episode_seed);
  options.selector_seed = sim::MixSeed(options_.selector_seed, episode_seed);
  auto mpc = MpcPlanner::Create(model_, options);
  if (!mpc.ok()) return mpc.status();
  mpc_ = *std::move(mpc);
  auto g = Encode(goal.rgb);
  if (!g.ok()) return g.status();
  goal_ = *std::move(g);
  goal_proprio_ = NormalizedProprio(goal.proprio);
  goal_proprio_emb_ = EmbedRawProprio(model_, goal.proprio);
  cache_.clear();
  return absl::OkStatus();
}

absl::StatusOr<PlanResult> ModelPlanner::Plan(std::span<const ObservedFrame* const> history,
                                              std::span<const double> /*sim_state: never read*/,
                                              std::span<const double> queued) {
  if (!mpc_) return absl::FailedPreconditionError("Plan before StartEpisode");
  const auto t0 = std::chrono::steady_clock::now();
  const int F0 = static_cast<int>(std::min<size_t>(history.size(), history_frames()));
  if (F0 < 1) return absl::InvalidArgumentError("history: no frames");
  history = history.subspan(history.size() - F0);
  const int T = model_.predictor_tokens(), E = model_.visual_width(), Pd = model_.proprio_dim();
  const int fsA = model_.step_action_dim();
  std::vector<float> visual(static_cast<size_t>(F0) * T * E), proprio(static_cast<size_t>(F0) * Pd);
  std::vector<float> actions(static_cast<size_t>(std::max(F0 - 1, 0)) * fsA);
  const Encoded* last = nullptr;
  for (int f = 0; f < F0; ++f) {
    auto e = EncodeCached(*history[f]);
    if (!e.ok()) return e.status();
    last = *e;
    std::copy(last->visual.begin(), last->visual.end(), visual.begin() + static_cast<size_t>(f) * T * E);
    const std::vector<float> p = NormalizedProprio(history[f]->proprio);
    std::copy(p.begin(), p.end(), proprio.begin() + static_cast<size_t>(f) * Pd);
    if (f + 1 < F0) {
      const auto& raw = history[f]->actions_after;
      if (raw.size() != static_cast<size_t>(fsA)) {
        return absl::InvalidArgumentError(
            absl::StrCat("history[", f, "].actions_after: ", raw.size(), " values, expected ", fsA));
      }
      const std::vector<float> norm = NormalizeRaw(model_.config().action, raw);
      std::copy(norm.begin(), norm.end(), actions.begin() + static_cast<size_t>(f) * fsA);
    }
  }
  RolloutContext ctx;
  ctx.history_frames = F0;
  ctx.history_visual = visual.data();
  ctx.history_proprio = proprio.data();
  ctx.history_actions = F0 > 1 ? actions.data() : nullptr;
  ctx.goal_visual = goal_.visual.data();
  ctx.goal_proprio = goal_proprio_.data();
  ctx.alpha = alpha_;
  const std::vector<float> pinned = NormalizeRaw(model_.config().action, queued);
  auto step = mpc_->Step(ctx, last->attention, scratch_, pool_, pinned);
  if (!step.ok()) return step.status();
  // The whole plan (H steps), denormalized; MpcPlanner returns only the executed part.
  PlanResult r;
  r.actions = DenormalizeToRaw(model_.config().action, step->plan);
  r.predicted_cost = step->best_cost;
  r.observed_cost =
      sparseplan::FrameCost(model_, last->visual.data(), goal_.visual.data(), {},
                            EmbedRawProprio(model_, history.back()->proprio), goal_proprio_emb_, alpha_);
  r.kept_tokens = step->subset.size();
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

absl::StatusOr<double> ModelPlanner::FrameCost(const ObservedFrame& a, const ObservedFrame& b) {
  auto ea = Encode(a.rgb);
  if (!ea.ok()) return ea.status();
  auto eb = Encode(b.rgb);
  if (!eb.ok()) return eb.status();
  return sparseplan::FrameCost(model_, ea->visual.data(), eb->visual.data(), {},
                               EmbedRawProprio(model_, a.proprio), EmbedRawProprio(model_, b.proprio),
                               alpha_);
}

}  // namespace sparseplan::eval
