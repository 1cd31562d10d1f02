// PlannerCore's one-shot calls: Rank (given candidates, ranked by imagined cost) and Plan (one CEM
// search), sharing one preamble (ResolveOneShot, EncodeOneShot).
#include <algorithm>
#include <vector>

#include "absl/strings/str_cat.h"
#include "server/frame_encoding.h"
#include "server/planner_core.h"
#include "server/planner_core_parts.h"

namespace sparseplan::server {

struct PlannerCore::OneShot {
  std::shared_ptr<const HostedModel> hosted;
  DecodedSettings settings;
  TimingsAcc timings;
  ContextBuffers inputs;
};

namespace {

// A one-shot call's imagination with a selector of its own, seeded by the request: a ranking pass of the K
// given candidates, or (candidates null) one CEM search, its own MPC step at the request's seed as given.
absl::StatusOr<Imagined> Imagine(Imagination& imagination, PlannerCore::OneShot& one, const float* candidates,
                                 int K, int H, const CallContext& call, ExpectedJob* expected) {
  TokenSelector selector(one.settings.selector, one.hosted->model->config().encoder.grid(),
                         one.settings.seed);
  ImagineRequest r;
  r.hosted = one.hosted;
  r.context = one.inputs.Context();
  r.settings = one.settings;
  r.cls_attention = one.inputs.last_cls_attention;
  r.candidates = candidates;
  r.K = K;
  r.H = H;
  r.cem_seed = one.settings.cem.seed;
  auto prepared = imagination.Prepare(r, selector, call);
  if (!prepared.ok()) return prepared.status();
  return imagination.Run(**prepared, call, &one.timings, expected);
}

}  // namespace

absl::Status PlannerCore::ResolveOneShot(const v1::ModelRef& ref, const v1::PlanningSettings& settings,
                                         const v1::History& history, const std::string& session_id,
                                         OneShot* out) {
  auto hosted = GetModel(models_, ref);
  if (!hosted.ok()) return hosted.status();
  auto decoded = DecodeSettings(settings);
  if (!decoded.ok()) return decoded.status();
  const io::ModelConfig& c = (*hosted)->model->config();
  if (absl::Status st = CheckHistory(history, c.predictor.num_hist, c.frameskip, "history"); !st.ok())
    return st;
  if (absl::Status st = CheckSessionId(session_id, "session_id"); !st.ok()) return st;
  out->hosted = *std::move(hosted);
  out->settings = *std::move(decoded);
  return absl::OkStatus();
}

absl::Status PlannerCore::EncodeOneShot(const v1::History& history, const v1::Goal& goal,
                                        const std::string& session_id, const CallContext& call,
                                        OneShot* one) {
  const std::shared_ptr<const HostedModel>& hosted = one->hosted;
  const WorldModel& model = *hosted->model;
  ContextBuffers* out = &one->inputs;
  const int F0 = history.observations_size();
  auto actions =
      DecodeActions(model, history.executed_actions(),
                    static_cast<int64_t>(F0 - 1) * model.config().frameskip, "history.executed_actions");
  if (!actions.ok()) return actions.status();
  // A session's goal: reuse its encoding when the goal's content is what was encoded for this model.
  const bool use_cache = !session_id.empty() && goal_cache_.enabled();
  GoalDigest digest{};
  if (use_cache) {
    digest = DigestGoal(goal);
    out->shared_goal = goal_cache_.Find(session_id, hosted, digest, absl::Now());
  }
  if (call.goal_source != nullptr) {
    *call.goal_source = !use_cache         ? GoalSource::kEncoded
                        : out->shared_goal ? GoalSource::kCacheHit
                                           : GoalSource::kCacheMiss;
  }
  std::vector<FrameInput> inputs;
  for (int i = 0; i < F0; ++i) {
    inputs.push_back({&history.observations(i).image(), &history.observations(i).proprio(),
                      absl::StrCat("history.observations[", i, "]")});
  }
  // The goal is encoded in an encoder call of its own, never together with the history: an image's
  // tokens may differ in the last bits with the other images of its call, and the history's must be
  // the same whether the goal came from the cache or not (a hit answers exactly like a fresh encode).
  auto frames = EncodeFrames(model, options_.limits, inputs, call, &one->timings);
  if (!frames.ok()) return frames.status();
  absl::StatusOr<std::vector<EncodedFrame>> goal_frames;
  if (out->shared_goal == nullptr) {
    goal_frames =
        EncodeFrames(model, options_.limits, {{&goal.image(), &goal.proprio(), "goal"}}, call, &one->timings);
    if (!goal_frames.ok()) return goal_frames.status();
  }
  for (int i = 0; i < F0; ++i) out->Append((*frames)[i]);
  out->actions = std::move(*actions);
  if (out->shared_goal == nullptr) {
    out->goal_visual = std::move((*goal_frames)[0].visual);
    out->goal_proprio = std::move((*goal_frames)[0].proprio);
    if (use_cache) {
      auto encoded = std::make_shared<EncodedGoal>();
      encoded->visual = out->goal_visual;
      encoded->proprio = out->goal_proprio;
      goal_cache_.Put(session_id, hosted, digest, std::move(encoded), absl::Now());
    }
  }
  out->last_cls_attention = std::move((*frames)[F0 - 1].cls_attention);
  return absl::OkStatus();
}

absl::StatusOr<v1::RankResponse> PlannerCore::Rank(const v1::RankRequest& request, const CallContext& call) {
  const auto start = Clock::now();
  ExpectedJob expected(batcher_);  // from now on a batch may wait for this request's job
  OneShot one;
  if (absl::Status st =
          ResolveOneShot(request.model(), request.settings(), request.history(), request.session_id(), &one);
      !st.ok()) {
    return st;
  }
  const WorldModel& model = *one.hosted->model;
  const io::ModelConfig& c = model.config();
  int K = 0, H = 0;
  auto candidates = DecodeCandidates(model, request.candidates(), options_.limits, &K, &H);
  if (!candidates.ok()) return candidates.status();
  if (absl::Status st = EncodeOneShot(request.history(), request.goal(), request.session_id(), call, &one);
      !st.ok()) {
    return st;
  }
  auto im = Imagine(imagination_, one, candidates->data(), K, H, call, &expected);
  if (!im.ok()) return im.status();

  v1::RankResponse response;
  for (int i : im->order) {
    v1::RankedCandidate* ranked = response.add_ranked();
    ranked->set_index(i);
    ranked->set_cost(im->costs[i]);
  }
  const int F0 = request.history().observations_size();
  SetBestCandidateChunk(request.history().observations(F0 - 1).timestep(), model, *im, request.candidates(),
                        static_cast<int64_t>(H) * c.frameskip, response.mutable_best());
  FillReport(*im, one.settings, model.predictor_tokens(), response.mutable_imagination());
  response.set_model_version(one.hosted->version);
  FillTimings(one.timings, start, response.mutable_timings());
  return response;
}

absl::StatusOr<v1::PlanResponse> PlannerCore::Plan(const v1::PlanRequest& request, const CallContext& call) {
  const auto start = Clock::now();
  ExpectedJob expected(batcher_);
  OneShot one;
  if (absl::Status st =
          ResolveOneShot(request.model(), request.settings(), request.history(), request.session_id(), &one);
      !st.ok()) {
    return st;
  }
  if (absl::Status st = EncodeOneShot(request.history(), request.goal(), request.session_id(), call, &one);
      !st.ok()) {
    return st;
  }
  const WorldModel& model = *one.hosted->model;
  const io::ModelConfig& c = model.config();
  auto im = Imagine(imagination_, one, nullptr, 0, 0, call, &expected);
  if (!im.ok()) return im.status();

  v1::PlanResponse response;
  const int execute = one.settings.execute_steps == 0 ? one.settings.cem.horizon : one.settings.execute_steps;
  const int F0 = request.history().observations_size();
  SetPlanChunk(request.history().observations(F0 - 1).timestep(), model, *im,
               static_cast<int64_t>(execute) * c.frameskip, response.mutable_chunk());
  for (float v : im->best_costs) response.add_iteration_best_costs(v);
  FillReport(*im, one.settings, model.predictor_tokens(), response.mutable_imagination());
  response.set_model_version(one.hosted->version);
  FillTimings(one.timings, start, response.mutable_timings());
  return response;
}

}  // namespace sparseplan::server
