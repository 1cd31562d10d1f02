// PlannerCore's imagination (drop ratio and CEM fitted to a latency budget, admission, the engine jobs)
// and the one-shot calls Rank and Plan; the Stream sessions are in planner_stream.cc.
#include "server/planner_core.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/synchronization/notification.h"
#include "core/model/embedders.h"
#include "core/plan/ranking.h"
#include "server/planner_core_parts.h"
#include "server/status_mapping.h"

namespace sparseplan::server {
namespace {

// Latency budgets: tokens are dropped up to this ratio (in tenths) before CEM iterations are cut, and
// iterations are cut down to this count before the sparsest ratio (0.9) is tried.
constexpr int kBudgetMaxDropTenths = 7;
constexpr int kBudgetMinIterations = 3;
// A request with a deadline is admitted only if its predicted completion times this is within it.
constexpr double kAdmissionHeadroom = 1.1;

double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Work for a caller that has gone (deadline passed, call cancelled) is not started: `stage` says
// which compute was skipped.
absl::Status CheckCallLive(const CallContext& call, const char* stage) {
  // Deadline first: gRPC also reports a call whose deadline passed as cancelled.
  if (absl::Now() >= call.deadline) {
    return absl::DeadlineExceededError(absl::StrCat("deadline expired before ", stage, "; nothing was run"));
  }
  if (call.cancelled && call.cancelled()) {
    return absl::CancelledError(absl::StrCat("request cancelled before ", stage));
  }
  return absl::OkStatus();
}

// Inputs are bounded so that costs stay finite (DecodeProprio, DecodeActions); a cost that is not is
// an engine fault, reported as such rather than returned.
absl::Status CheckFinite(const std::vector<float>& costs, const char* what) {
  for (size_t i = 0; i < costs.size(); ++i) {
    if (!std::isfinite(costs[i])) {
      return absl::InternalError(absl::StrCat("imagination gave a non-finite cost (", what, " ", i,
                                              "); the request's inputs were within bounds: please report it"));
    }
  }
  return absl::OkStatus();
}

// The per-request work limit (PlannerCoreOptions::max_request_seconds): `seconds` predicted for `jobs`
// engine jobs (CEM iterations, or 1 for a ranking pass) of K candidates over H steps at S of T tokens.
absl::Status CheckWork(double seconds, int K, int H, int jobs, int S, int T, double limit_seconds) {
  if (limit_seconds <= 0 || seconds <= limit_seconds) return absl::OkStatus();
  return absl::ResourceExhaustedError(absl::StrFormat(
      "settings: the imagination asked for (%d candidates x horizon %d x %d %s, %d of %d tokens) is predicted "
      "to take %.1f s, over this server's per-request work limit of %.1f s (--max-request-seconds); use "
      "fewer samples, a shorter horizon, fewer iterations or a higher drop_ratio, or set latency_budget_ms",
      K, H, jobs, jobs == 1 ? "pass" : "iterations", S, T, seconds, limit_seconds));
}

}  // namespace

void FillTimings(const TimingsAcc& t, Clock::time_point start, v1::ServerTimings* out) {
  out->set_queue_ms(t.queue * 1e3);
  out->set_decode_ms(t.decode * 1e3);
  out->set_encode_ms(t.encode * 1e3);
  out->set_imagine_ms(t.imagine * 1e3);
  out->set_total_ms(Since(start) * 1e3);
}

void FillReport(const Imagined& im, const DecodedSettings& s, int T, v1::ImaginationReport* out) {
  out->set_drop_ratio(im.subset.drop_ratio());
  out->set_tokens_kept(im.subset.size());
  out->set_tokens_total(T);
  out->set_selector(SelectorKindName(im.single_token ? SelectorKind::kFull : s.selector));
  out->set_chosen_by_budget(im.chosen_by_budget);
  out->set_predictor_calls(im.predictor_calls);
  out->set_batched_with(im.batched_with);
  out->set_cem_iterations(im.cem_iterations);
}

void SetChunk(int64_t start, const float* raw, int64_t rows, int A, float cost, int index, v1::ActionChunk* c) {
  c->set_start_timestep(start);
  c->mutable_actions()->add_shape(rows);
  c->mutable_actions()->add_shape(A);
  c->mutable_actions()->mutable_values()->Add(raw, raw + rows * A);
  c->set_cost(cost);
  c->set_candidate_index(index);
}

void AppendFrame(const EncodedFrame& f, ContextBuffers* h) {
  h->visual.insert(h->visual.end(), f.visual.begin(), f.visual.end());
  h->proprio.insert(h->proprio.end(), f.proprio.begin(), f.proprio.end());
  ++h->frames;
}

absl::StatusOr<std::shared_ptr<const HostedModel>> GetModel(ModelRepository& models, const v1::ModelRef& ref) {
  return models.Get(ref.name().empty() ? "default" : ref.name(), ref.version());
}

absl::Status CheckHistory(const v1::History& history, int num_hist, int frameskip, const std::string& field) {
  const int n = history.observations_size();
  if (n < 1 || n > num_hist) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ".observations: ", n, " observations, the model takes 1..", num_hist));
  }
  for (int i = 0; i < n; ++i) {
    if (history.observations(i).timestep() < 0) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".observations[", i, "].timestep: must be >= 0"));
    }
    if (i > 0 && history.observations(i).timestep() - history.observations(i - 1).timestep() != frameskip) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".observations[", i, "].timestep: ",
                                                     history.observations(i).timestep(), " after ",
                                                     history.observations(i - 1).timestep(),
                                                     ": frames must be frameskip (", frameskip, ") steps apart"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<EncodedFrame>> PlannerCore::EncodeImages(
    const WorldModel& model, const std::vector<const v1::Image*>& images,
    const std::vector<const google::protobuf::RepeatedField<float>*>& proprio, const std::vector<std::string>& fields,
    const CallContext& call, TimingsAcc* timings) {
  const io::ModelConfig& c = model.config();
  auto t0 = Clock::now();
  std::vector<DecodedImage> decoded;
  std::vector<EncodedFrame> frames(images.size());
  for (size_t i = 0; i < images.size(); ++i) {
    auto img = DecodeImage(*images[i], c.encoder.image_size, options_.limits, fields[i] + ".image");
    if (!img.ok()) return img.status();
    decoded.push_back(std::move(*img));
    auto p = DecodeProprio(model, *proprio[i], fields[i] + ".proprio");
    if (!p.ok()) return p.status();
    frames[i].proprio = std::move(*p);
  }
  timings->decode += Since(t0);
  // Everything is validated; the encoder is the first real compute.
  if (absl::Status st = CheckCallLive(call, "encoding"); !st.ok()) return st;
  t0 = Clock::now();
  std::vector<ImageView> views;
  for (const DecodedImage& d : decoded) views.push_back({d.pixels.data(), d.size, d.size, 3, 0});
  EncoderOutput out;
  // Encoding runs on the request's own thread (a one-thread pool runs inline), so frames of different
  // requests encode concurrently instead of queueing behind each other and the batcher on the shared pool.
  ComputePool inline_pool(1);
  if (absl::Status st = model.encoder().Encode(views, inline_pool, &out); !st.ok()) return st;
  // The visual tokens the model runs on: P patch tokens, or the CLS token of a CLS-token model.
  const int P = c.num_patches(), T = c.predictor_tokens(), E = c.encoder.width, heads = c.encoder.heads;
  for (size_t i = 0; i < frames.size(); ++i) {
    const float* visual = model.PredictorVisual(out, static_cast<int>(i));
    frames[i].visual.assign(visual, visual + static_cast<size_t>(T) * E);
    frames[i].cls_attention.assign(P, 0.0f);
    for (int h = 0; h < heads; ++h)
      for (int p = 0; p < P; ++p) frames[i].cls_attention[p] += out.cls_attention[(i * heads + h) * P + p] / heads;
  }
  timings->encode += Since(t0);
  return frames;
}

absl::Status PlannerCore::RunJob(const std::shared_ptr<const HostedModel>& hosted, const RolloutProblem& problem,
                                 const CallContext& call, bool continuation, bool expect_next,
                                 ExpectedJob* expected, TimingsAcc* timings, int64_t* batched_with) {
  absl::Notification done;
  absl::Status result;
  JobReport report;
  RolloutJob job;
  job.model = hosted;
  job.problem = problem;
  job.client_id = call.client_id;
  job.deadline = call.deadline;
  job.cancelled = call.cancelled;
  job.done = [&](const absl::Status& st, const JobReport& r) {
    result = st;
    report = r;
    done.Notify();
  };
  job.continuation = continuation;
  const bool fulfils = expected->armed();
  job.fulfils_expectation = fulfils;
  job.expect_next = expect_next;
  if (absl::Status st = CheckCallLive(call, "imagination"); !st.ok()) return st;
  if (absl::Status st = batcher_.Schedule(std::move(job)); !st.ok()) return st;
  if (fulfils) expected->set_armed(false);
  done.WaitForNotification();  // the batcher completes every job it accepted, even when draining
  if (report.expectation_armed) expected->set_armed(true);
  timings->queue += report.queue_seconds;
  timings->imagine += report.engine_seconds;
  *batched_with = std::max<int64_t>(*batched_with, report.batch_jobs - 1);
  return result;
}

absl::StatusOr<Imagined> PlannerCore::Imagine(const std::shared_ptr<const HostedModel>& hosted, RolloutContext context,
                                              const DecodedSettings& settings, TokenSelector& selector,
                                              std::span<const float> cls_attention, const float* candidates, int K,
                                              int H, std::span<const float> warm_start,
                                              std::span<const float> pinned, const CallContext& call,
                                              TimingsAcc* timings, ExpectedJob* expected) {
  const WorldModel& model = *hosted->model;
  const int T = model.predictor_tokens();  // tokens per frame: subsets and the budget's kept counts are of T
  Imagined im;
  float drop = static_cast<float>(options_.default_drop_ratio);
  if (settings.has_drop_ratio) drop = settings.drop_ratio;
  if (settings.selector == SelectorKind::kFull) drop = 0.0f;
  // A CLS-token model has one token per frame: a requested drop ratio or latency budget is clamped to
  // the full (one-token) subset and the report says so (drop ratio 0, 1 of 1 token, selector "full",
  // not chosen by budget). docs/BUNDLE.md, "CLS-token models".
  im.single_token = model.cls_tokens();
  CemOptions cem = settings.cem;
  if (settings.has_budget && !im.single_token) {
    // The smallest drop ratio up to kBudgetMaxDrop whose predicted time (queue ahead + our jobs) fits the
    // budget; when none does, fewer CEM iterations at that drop ratio, then the sparsest ratio:
    // imagination degrades before work is rejected. With the full selector only iterations can give.
    const bool full = settings.selector == SelectorKind::kFull;
    const int jobs = candidates ? 1 : cem.iterations;
    const int k = candidates ? K : cem.samples, h = candidates ? H : cem.horizon;
    // Predicted time to completion: this request's jobs plus the queue's share ahead of them.
    auto seconds = [&](float d, int n) {
      const double own = n * hosted->cost->PredictSeconds({k, h, KeptCount(T, d), context.history_frames});
      return batcher_.PredictedCompletionSeconds(call.client_id, own);
    };
    const double budget = settings.latency_budget_ms * 1e-3;
    // CEM iterations that fit at drop ratio d, from its per-iteration time (unclamped).
    auto iterations_at = [&](float d) {
      const double per = hosted->cost->PredictSeconds({k, h, KeptCount(T, d), context.history_frames});
      const double queue = seconds(d, jobs) - jobs * per;
      return per > 0 ? static_cast<int>((budget - queue) / per) : jobs;
    };
    bool fits = false;
    for (int step = 0; step <= (full ? 0 : kBudgetMaxDropTenths) && !fits; ++step) {
      drop = step / 10.0f;
      fits = seconds(drop, jobs) <= budget;
    }
    if (!fits && candidates == nullptr) {
      // At least kBudgetMinIterations at this ratio before going sparser still.
      const int n = iterations_at(drop);
      if (n >= kBudgetMinIterations || full) {
        cem.iterations = std::clamp(n, 1, jobs);
        fits = true;
      }
    }
    if (!fits && !full) {
      drop = 0.9f;
      if (candidates == nullptr) cem.iterations = std::clamp(iterations_at(drop), 1, jobs);
    }
    im.chosen_by_budget = true;
  }
  im.cem_iterations = candidates ? 0 : cem.iterations;
  // The budget above is met by prediction; work that arrives later shares the engine and slows this
  // search. CEM is an anytime search: the CEM loop below returns the plan so far once another iteration
  // would end past the budget, so the answer keeps its time even when the prediction did not.
  const absl::Time budget_end = settings.has_budget && !im.single_token
                                    ? absl::Now() + absl::Milliseconds(settings.latency_budget_ms)
                                    : absl::InfiniteFuture();
  if (im.single_token) {
    im.subset = FullSubset(1);
  } else {
    auto subset = selector.Select(drop, cls_attention);
    if (!subset.ok()) return subset.status();
    im.subset = std::move(*subset);
  }
  {
    const int k = candidates ? K : cem.samples, h = candidates ? H : cem.horizon, jobs = candidates ? 1 : cem.iterations;
    const int S = static_cast<int>(im.subset.size());
    const double own = jobs * hosted->cost->PredictSeconds({k, h, S, context.history_frames});
    if (absl::Status st = CheckWork(own, k, h, jobs, S, T, options_.max_request_seconds); !st.ok()) return st;
    // Overload: a request that would complete only after its deadline is refused now, with a retry
    // hint, rather than queued to expire after the work of others has made it late.
    if (call.deadline != absl::InfiniteFuture()) {
      const double done = batcher_.PredictedCompletionSeconds(call.client_id, own);
      const double left = absl::ToDoubleSeconds(call.deadline - absl::Now());
      if (own > left) {
        // Not an overload: alone on the server it would still be late, and a retry would be too.
        return absl::DeadlineExceededError(absl::StrFormat(
            "deadline: the imagination asked for is predicted to take %.0f ms, more than the %.0f ms left; "
            "nothing was run",
            own * 1e3, std::max(0.0, left) * 1e3));
      }
      // 10% headroom for the cost model's error: a request admitted at the edge would often expire.
      if (done * kAdmissionHeadroom > left) {
        absl::Status st = absl::ResourceExhaustedError(absl::StrFormat(
            "planner overloaded: this request would complete in about %.0f ms (%.0f ms of it queued behind "
            "others), after its deadline in %.0f ms; retry later or with a later deadline",
            done * 1e3, (done - own) * 1e3, std::max(0.0, left) * 1e3));
        SetRetryAfterMs(st, std::clamp<int64_t>(static_cast<int64_t>((done - own) * 1e3), 10, 10000));
        return st;
      }
    }
  }
  context.subset = im.subset.indices;
  context.alpha = settings.alpha;

  if (candidates != nullptr) {
    im.costs.assign(K, 0.0f);
    RolloutProblem problem{context, K, H, candidates, im.costs.data(), nullptr};
    if (absl::Status st = ValidateRolloutProblem(model, problem); !st.ok()) return st;
    if (absl::Status st = RunJob(hosted, problem, call, /*continuation=*/false, /*expect_next=*/false, expected,
                                 timings, &im.batched_with);
        !st.ok()) {
      return st;
    }
    im.predictor_calls = H;
    if (absl::Status st = CheckFinite(im.costs, "candidate"); !st.ok()) return st;
    return im;
  }
  CemSearch search(cem, model.step_action_dim(), model.normalized_action_low(), model.normalized_action_high(),
                   warm_start, pinned);
  std::vector<float> costs(cem.samples);
  while (!search.done()) {
    RolloutProblem problem{context, cem.samples, cem.horizon, search.candidates().data(), costs.data(), nullptr};
    if (search.iteration() == 0) {
      if (absl::Status st = ValidateRolloutProblem(model, problem); !st.ok()) return st;
    }
    // Admission is decided once per request: later iterations of an admitted search are never
    // refused for queue length, so admitted work completes.
    const bool continuation = search.iteration() > 0;
    const bool more = search.iteration() + 1 < cem.iterations;
    const absl::Time started = absl::Now();
    if (absl::Status st = RunJob(hosted, problem, call, continuation, more, expected, timings, &im.batched_with);
        !st.ok()) {
      return st;
    }
    im.predictor_calls += cem.horizon;
    search.Update(costs);
    const absl::Time now = absl::Now();
    if (!search.done() && now + (now - started) > budget_end) break;  // the next iteration would end late
  }
  im.cem_iterations = search.iteration();
  im.plan = search.mean();
  im.best_costs = search.best_costs();
  if (absl::Status st = CheckFinite(im.best_costs, "iteration"); !st.ok()) return st;
  return im;
}

namespace {

// The model, settings and history check shared by the one-shot calls (Rank, Plan), in that order.
struct ResolvedOneShot {
  std::shared_ptr<const HostedModel> hosted;
  DecodedSettings settings;
};

absl::StatusOr<ResolvedOneShot> ResolveOneShot(ModelRepository& models, const v1::ModelRef& ref,
                                               const v1::PlanningSettings& settings, const v1::History& history) {
  auto hosted = GetModel(models, ref);
  if (!hosted.ok()) return hosted.status();
  auto decoded = DecodeSettings(settings);
  if (!decoded.ok()) return decoded.status();
  const io::ModelConfig& c = (*hosted)->model->config();
  if (absl::Status st = CheckHistory(history, c.predictor.num_hist, c.frameskip, "history"); !st.ok()) return st;
  return ResolvedOneShot{std::move(*hosted), std::move(*decoded)};
}

}  // namespace

absl::Status PlannerCore::EncodeOneShot(const std::shared_ptr<const HostedModel>& hosted,
                                        const v1::History& history, const v1::Goal& goal,
                                        const std::string& session_id, const CallContext& call,
                                        TimingsAcc* timings, ContextBuffers* out) {
  const WorldModel& model = *hosted->model;
  const int F0 = history.observations_size();
  auto actions = DecodeActions(model, history.executed_actions(),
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
    *call.goal_source = !use_cache ? GoalSource::kEncoded
                        : out->shared_goal ? GoalSource::kCacheHit
                                           : GoalSource::kCacheMiss;
  }
  std::vector<const v1::Image*> images;
  std::vector<const google::protobuf::RepeatedField<float>*> proprio;
  std::vector<std::string> fields;
  for (int i = 0; i < F0; ++i) {
    images.push_back(&history.observations(i).image());
    proprio.push_back(&history.observations(i).proprio());
    fields.push_back(absl::StrCat("history.observations[", i, "]"));
  }
  // The goal is encoded in an encoder call of its own, never together with the history: an image's
  // tokens may differ in the last bits with the other images of its call, and the history's must be
  // the same whether the goal came from the cache or not (a hit answers exactly like a fresh encode).
  auto frames = EncodeImages(model, images, proprio, fields, call, timings);
  if (!frames.ok()) return frames.status();
  absl::StatusOr<std::vector<EncodedFrame>> goal_frames;
  if (out->shared_goal == nullptr) {
    goal_frames = EncodeImages(model, {&goal.image()}, {&goal.proprio()}, {"goal"}, call, timings);
    if (!goal_frames.ok()) return goal_frames.status();
  }
  for (int i = 0; i < F0; ++i) AppendFrame((*frames)[i], out);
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

namespace {

// A one-shot request's optional session id, checked like Stream's open.session_id.
absl::Status CheckSessionId(const std::string& session_id) {
  if (session_id.size() > 128) return absl::InvalidArgumentError("session_id: longer than 128 bytes");
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<v1::RankResponse> PlannerCore::Rank(const v1::RankRequest& request, const CallContext& call) {
  const auto start = Clock::now();
  ExpectedJob expected(batcher_);  // from now on a batch may wait for this request's job
  TimingsAcc timings;
  auto resolved = ResolveOneShot(models_, request.model(), request.settings(), request.history());
  if (!resolved.ok()) return resolved.status();
  if (absl::Status st = CheckSessionId(request.session_id()); !st.ok()) return st;
  const std::shared_ptr<const HostedModel>* hosted = &resolved->hosted;
  const DecodedSettings* settings = &resolved->settings;
  const WorldModel& model = *(*hosted)->model;
  const io::ModelConfig& c = model.config();
  int K = 0, H = 0;
  auto candidates = DecodeCandidates(model, request.candidates(), options_.limits, &K, &H);
  if (!candidates.ok()) return candidates.status();
  const int F0 = request.history().observations_size();
  ContextBuffers h;
  if (absl::Status st = EncodeOneShot(*hosted, request.history(), request.goal(), request.session_id(), call, &timings, &h);
      !st.ok()) {
    return st;
  }
  TokenSelector selector(settings->selector, c.encoder.grid(), settings->seed);
  auto im = Imagine(*hosted, h.Context(), *settings, selector, h.last_cls_attention, candidates->data(), K, H, {}, {}, call,
                    &timings, &expected);
  if (!im.ok()) return im.status();

  v1::RankResponse response;
  const std::vector<int> order = StableArgsort(im->costs);
  for (int i : order) {
    v1::RankedCandidate* r = response.add_ranked();
    r->set_index(i);
    r->set_cost(im->costs[i]);
  }
  const int64_t rows = static_cast<int64_t>(H) * c.frameskip;
  const float* best = request.candidates().values().data() + static_cast<int64_t>(order[0]) * rows * c.action.dim;
  SetChunk(request.history().observations(F0 - 1).timestep(), best, rows, c.action.dim, im->costs[order[0]], order[0],
           response.mutable_best());
  FillReport(*im, *settings, model.predictor_tokens(), response.mutable_imagination());
  response.set_model_version((*hosted)->version);
  FillTimings(timings, start, response.mutable_timings());
  return response;
}

absl::StatusOr<v1::PlanResponse> PlannerCore::Plan(const v1::PlanRequest& request, const CallContext& call) {
  const auto start = Clock::now();
  ExpectedJob expected(batcher_);
  TimingsAcc timings;
  auto resolved = ResolveOneShot(models_, request.model(), request.settings(), request.history());
  if (!resolved.ok()) return resolved.status();
  if (absl::Status st = CheckSessionId(request.session_id()); !st.ok()) return st;
  const std::shared_ptr<const HostedModel>* hosted = &resolved->hosted;
  const DecodedSettings* settings = &resolved->settings;
  const WorldModel& model = *(*hosted)->model;
  const io::ModelConfig& c = model.config();
  const int F0 = request.history().observations_size();
  ContextBuffers h;
  if (absl::Status st = EncodeOneShot(*hosted, request.history(), request.goal(), request.session_id(), call, &timings, &h);
      !st.ok()) {
    return st;
  }
  TokenSelector selector(settings->selector, c.encoder.grid(), settings->seed);
  auto im = Imagine(*hosted, h.Context(), *settings, selector, h.last_cls_attention, nullptr, 0, 0, {}, {}, call, &timings, &expected);
  if (!im.ok()) return im.status();

  v1::PlanResponse response;
  const int execute = settings->execute_steps == 0 ? settings->cem.horizon : settings->execute_steps;
  const int64_t rows = static_cast<int64_t>(execute) * c.frameskip;
  std::vector<float> raw(rows * c.action.dim);
  DenormalizeVectors(c.action, im->plan.data(), static_cast<int64_t>(raw.size()), raw.data());
  SetChunk(request.history().observations(F0 - 1).timestep(), raw.data(), rows, c.action.dim, im->best_costs.back(), -1,
           response.mutable_chunk());
  for (float v : im->best_costs) response.add_iteration_best_costs(v);
  FillReport(*im, *settings, model.predictor_tokens(), response.mutable_imagination());
  response.set_model_version((*hosted)->version);
  FillTimings(timings, start, response.mutable_timings());
  return response;
}

}  // namespace sparseplan::server
