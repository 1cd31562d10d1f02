#include "bench/eval/sim_planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "bench/eval/objective.h"
#include "core/model/embedders.h"
#include "core/model/preprocess.h"
#include "core/plan/mpc_search.h"
#include "sim/random.h"

namespace sparseplan::eval {

SimPlanner::SimPlanner(const WorldModel& model, std::unique_ptr<sim::Env> sim_copy,
                       const SimPlannerOptions& options, ComputePool& pool)
    : model_(model), sim_(std::move(sim_copy)), options_(options), pool_(pool) {}

absl::Status SimPlanner::StartEpisode(uint64_t episode_seed, const EpisodeGoal& goal) {
  if (absl::Status st = ValidateCemOptions(options_.cem); !st.ok()) return st;
  // The copy's per-episode layout (Wall's door) comes from the reset seed, exactly as the episode's.
  if (auto obs = sim_->Reset(episode_seed); !obs.ok()) return obs.status();
  episode_seed_ = episode_seed;
  step_count_ = 0;
  goal_ = goal;
  selector_ = std::make_unique<TokenSelector>(SelectorKind::kRandom, model_.config().encoder.grid(),
                                              sim::MixSeed(options_.cem.seed ^ 0x5e1ec7, episode_seed));
  if (options_.cost == SimCost::kLatent) {
    if (model_.cls_tokens()) return absl::InvalidArgumentError("sim-latent: needs a patch-token model");
    auto visual = EncodeOne(goal.rgb);
    if (!visual.ok()) return visual.status();
    goal_visual_ = *std::move(visual);
    goal_proprio_emb_ = EmbedRawProprio(model_, goal.proprio);
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<float>> SimPlanner::EncodeOne(const std::vector<uint8_t>& rgb) {
  const int side = sim_->image_size();
  ImageView view{rgb.data(), side, side, 3, 0};
  EncoderOutput out;
  if (absl::Status st = model_.encoder().Encode(std::span<const ImageView>(&view, 1), pool_, &out);
      !st.ok()) {
    return st;
  }
  const float* v = model_.PredictorVisual(out, 0);
  return std::vector<float>(v, v + static_cast<size_t>(model_.predictor_tokens()) * model_.visual_width());
}

absl::Status SimPlanner::Score(const std::vector<float>& candidates, std::span<const double> sim_state,
                               const std::vector<int32_t>& subset, std::vector<float>* costs) {
  const auto& ac = model_.config().action;
  const int A = ac.dim, fsA = model_.step_action_dim(), H = options_.cem.horizon;
  const int N = static_cast<int>(candidates.size() / (static_cast<size_t>(H) * fsA));
  const int side = sim_->image_size();
  costs->assign(N, 0.0f);
  std::vector<double> raw;
  std::vector<double> action(A);
  std::vector<std::vector<uint8_t>> frames;
  std::vector<std::vector<double>> proprios;
  if (options_.cost == SimCost::kLatent) {
    frames.assign(N, std::vector<uint8_t>(static_cast<size_t>(side) * side * 3));
    proprios.resize(N);
  }
  for (int n = 0; n < N; ++n) {
    if (absl::Status st = sim_->SetState(sim_state); !st.ok()) return st;
    raw = DenormalizeToRaw(ac, std::span<const float>(candidates)
                                   .subspan(static_cast<size_t>(n) * H * fsA, static_cast<size_t>(H) * fsA));
    bool unstable = false;
    for (int i = 0; i < H * fsA / A && !unstable; ++i) {
      for (int d = 0; d < A; ++d) action[d] = raw[static_cast<size_t>(i) * A + d];
      auto obs = sim_->Step(action);
      if (!obs.ok()) unstable = true;  // an unstable rollout is the worst candidate, not an error
    }
    if (unstable) {
      (*costs)[n] = std::numeric_limits<float>::max();
      continue;
    }
    if (options_.cost == SimCost::kState) {
      (*costs)[n] = static_cast<float>(sim_->DistanceToGoal(goal_.state));
    } else {
      if (absl::Status st = sim_->Render(frames[n]); !st.ok()) return st;
      proprios[n] = sim_->Proprio();
    }
  }
  if (options_.cost == SimCost::kState) return absl::OkStatus();

  std::vector<ImageView> views(N);
  for (int n = 0; n < N; ++n) views[n] = ImageView{frames[n].data(), side, side, 3, 0};
  EncoderOutput out;
  if (absl::Status st = model_.encoder().Encode(views, pool_, &out); !st.ok()) return st;
  for (int n = 0; n < N; ++n) {
    if ((*costs)[n] == std::numeric_limits<float>::max()) continue;
    (*costs)[n] = static_cast<float>(
        sparseplan::FrameCost(model_, model_.PredictorVisual(out, n), goal_visual_.data(), subset,
                              EmbedRawProprio(model_, proprios[n]), goal_proprio_emb_, options_.alpha));
  }
  return absl::OkStatus();
}

absl::StatusOr<PlanResult> SimPlanner::Plan(std::span<const ObservedFrame* const> history,
                                            std::span<const double> sim_state,
                                            std::span<const double> queued) {
  if (!selector_) return absl::FailedPreconditionError("Plan before StartEpisode");
  const auto t0 = std::chrono::steady_clock::now();
  const int fsA = model_.step_action_dim();
  std::vector<int32_t> subset;
  int kept = 0;
  if (options_.cost == SimCost::kLatent) {
    auto s = selector_->Select(options_.drop_ratio);
    if (!s.ok()) return s.status();
    subset = s->indices;
    kept = s->size();
  }
  CemOptions cem = options_.cem;
  cem.seed = MpcStepSeed(sim::MixSeed(options_.cem.seed, episode_seed_), step_count_);  // as MpcPlanner seeds
  // Every planned step is executed, so a warm start would be all zeros: each search starts at the prior.
  const std::vector<float> pinned = NormalizeRaw(model_.config().action, queued);
  if (pinned.size() > static_cast<size_t>(cem.horizon) * fsA) {
    return absl::InvalidArgumentError(absl::StrCat("queued: ", pinned.size() / model_.config().action.dim,
                                                   " actions, the plan has ",
                                                   cem.horizon * fsA / model_.config().action.dim));
  }
  CemSearch search(cem, fsA, model_.normalized_action_low(), model_.normalized_action_high(), {}, pinned);
  std::vector<float> costs;
  while (!search.done()) {
    if (absl::Status st = Score(search.candidates(), sim_state, subset, &costs); !st.ok()) return st;
    search.Update(costs);
  }
  ++step_count_;
  PlanResult r;
  r.actions = DenormalizeToRaw(model_.config().action, search.mean());
  r.predicted_cost = search.best_costs().back();
  r.kept_tokens = kept;
  if (options_.cost == SimCost::kLatent && !history.empty()) {  // the stopping rule's observed cost
    auto visual = EncodeOne(history.back()->rgb);
    if (!visual.ok()) return visual.status();
    r.observed_cost = sparseplan::FrameCost(model_, visual->data(), goal_visual_.data(), {},
                                            EmbedRawProprio(model_, history.back()->proprio),
                                            goal_proprio_emb_, options_.alpha);
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace sparseplan::eval
