#include "server/imagination.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/synchronization/notification.h"
#include "core/plan/ranking.h"
#include "server/status_mapping.h"

namespace sparseplan::server {
namespace {

// A request with a deadline is admitted only if its predicted completion times this is within it.
constexpr double kAdmissionHeadroom = 1.1;

// Inputs are bounded so that costs stay finite (DecodeProprio, DecodeActions); a cost that is not is
// an engine fault, reported as such rather than returned.
absl::Status CheckFinite(const std::vector<float>& costs, const char* what) {
  for (size_t i = 0; i < costs.size(); ++i) {
    if (!std::isfinite(costs[i])) {
      return absl::InternalError(
          absl::StrCat("imagination gave a non-finite cost (", what, " ", i,
                       "); the request's inputs were within bounds: please report it"));
    }
  }
  return absl::OkStatus();
}

// The per-request work limit (ImaginationOptions::max_request_seconds): `seconds` predicted for `jobs`
// engine jobs (CEM iterations, or 1 for a ranking pass) of K candidates over H steps at S of T tokens.
absl::Status CheckWork(double seconds, int K, int H, int jobs, int S, int T, double limit_seconds) {
  if (limit_seconds <= 0 || seconds <= limit_seconds) return absl::OkStatus();
  return absl::ResourceExhaustedError(absl::StrFormat(
      "settings: the imagination asked for (%d candidates x horizon %d x %d %s, %d of %d tokens) is "
      "predicted "
      "to take %.1f s, over this server's per-request work limit of %.1f s (--max-request-seconds); use "
      "fewer samples, a shorter horizon, fewer iterations or a higher drop_ratio, or set latency_budget_ms",
      K, H, jobs, jobs == 1 ? "pass" : "iterations", S, T, seconds, limit_seconds));
}

}  // namespace

absl::Status Imagination::Admit(double own, int k, int h, int jobs, int S, int T,
                                const CallContext& call) const {
  if (absl::Status st = CheckWork(own, k, h, jobs, S, T, options_.max_request_seconds); !st.ok()) return st;
  if (call.deadline == absl::InfiniteFuture()) return absl::OkStatus();
  // Overload: a request that would complete only after its deadline is refused now, with a retry
  // hint, rather than queued to expire after the work of others has made it late.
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
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<PreparedImagination>> Imagination::Prepare(const ImagineRequest& r,
                                                                          TokenSelector& selector,
                                                                          const CallContext& call) const {
  const WorldModel& model = *r.hosted->model;
  const DecodedSettings& settings = r.settings;
  const int T = model.predictor_tokens();  // tokens per frame: subsets and the budget's kept counts are of T
  const bool ranking = r.candidates != nullptr;
  auto prepared = std::make_unique<PreparedImagination>();
  prepared->hosted_ = r.hosted;
  Imagined& im = prepared->imagined_;
  float drop = static_cast<float>(options_.default_drop_ratio);
  if (settings.has_drop_ratio) drop = settings.drop_ratio;
  if (settings.selector == SelectorKind::kFull) drop = 0.0f;
  // A CLS-token model has one token per frame: a requested drop ratio or latency budget is clamped to
  // the full (one-token) subset and the report says so (drop ratio 0, 1 of 1 token, selector "full",
  // not chosen by budget). docs/BUNDLE.md, "CLS-token models".
  im.single_token = model.cls_tokens();
  CemOptions cem = settings.cem;
  cem.seed = r.cem_seed;
  const int k = ranking ? r.K : cem.samples, h = ranking ? r.H : cem.horizon;
  if (settings.has_budget && !im.single_token) {
    BudgetedWork work;
    work.candidates = k;
    work.horizon = h;
    work.jobs = ranking ? 1 : cem.iterations;
    work.ranking = ranking;
    work.full_selector = settings.selector == SelectorKind::kFull;
    work.tokens = T;
    work.history_frames = r.context.history_frames;
    const std::string& client = call.client_id;
    const BudgetChoice choice = FitLatencyBudget(
        *r.hosted->cost, [&](double own) { return batcher_.PredictedCompletionSeconds(client, own); },
        settings.latency_budget_ms * 1e-3, work);
    drop = choice.drop_ratio;
    if (!ranking) cem.iterations = choice.iterations;
    im.chosen_by_budget = true;
    // The fit is met by prediction; work that arrives later shares the engine and slows this search.
    // CEM is an anytime search: Run returns the plan so far once another iteration would end past the
    // budget, so the answer keeps its time even when the prediction did not.
    prepared->budget_end_ = absl::Now() + absl::Milliseconds(settings.latency_budget_ms);
  }
  RolloutContext context = r.context;
  context.alpha = settings.alpha;
  if (ranking) {
    auto subset = ChooseSubset(model, selector, drop, r.cls_attention);
    if (!subset.ok()) return subset.status();
    im.subset = std::move(*subset);
  } else {
    MpcSearchInputs inputs;
    inputs.context = context;
    inputs.cem = cem;
    inputs.drop_ratio = drop;
    inputs.cls_attention = r.cls_attention;
    inputs.warm_start = r.warm_start;
    inputs.pinned = r.pinned;
    auto search = MpcSearch::Start(model, selector, inputs);
    if (!search.ok()) return search.status();
    prepared->search_ = *std::move(search);
    im.subset = prepared->search_->subset();
  }
  const int jobs = ranking ? 1 : cem.iterations, S = static_cast<int>(im.subset.size());
  const double own = jobs * r.hosted->cost->PredictSeconds({k, h, S, r.context.history_frames});
  if (absl::Status st = Admit(own, k, h, jobs, S, T, call); !st.ok()) return st;
  if (ranking) {
    im.costs.assign(r.K, 0.0f);
    context.subset = im.subset.indices;
    prepared->ranking_ = RolloutProblem{context, r.K, r.H, r.candidates, im.costs.data(), nullptr};
    if (absl::Status st = ValidateRolloutProblem(model, prepared->ranking_); !st.ok()) return st;
  }
  im.cem_iterations = ranking ? 0 : cem.iterations;
  return prepared;
}

absl::StatusOr<Imagined> Imagination::Run(PreparedImagination& p, const CallContext& call,
                                          TimingsAcc* timings, ExpectedJob* expected) {
  Imagined& im = p.imagined_;
  if (p.search_ == nullptr) {
    if (absl::Status st = RunJob(p.hosted_, p.ranking_, call, /*continuation=*/false, /*expect_next=*/false,
                                 expected, timings, &im.batched_with);
        !st.ok()) {
      return st;
    }
    im.predictor_calls = p.ranking_.horizon;
    if (absl::Status st = CheckFinite(im.costs, "candidate"); !st.ok()) return st;
    im.order = StableArgsort(im.costs);
    return std::move(im);
  }
  MpcSearch& search = *p.search_;
  const int iterations = search.cem().iterations;
  while (!search.done()) {
    // Admission is decided once per request: later iterations of an admitted search are never
    // refused for queue length, so admitted work completes.
    const bool continuation = search.iterations_run() > 0;
    const bool more = search.iterations_run() + 1 < iterations;
    const absl::Time started = absl::Now();
    if (absl::Status st = RunJob(p.hosted_, search.problem(), call, continuation, more, expected, timings,
                                 &im.batched_with);
        !st.ok()) {
      return st;
    }
    im.predictor_calls += search.cem().horizon;
    search.Update();
    const absl::Time now = absl::Now();
    if (!search.done() && now + (now - started) > p.budget_end_) search.Stop();  // the next would end late
  }
  im.cem_iterations = search.iterations_run();
  im.plan = search.plan();
  im.raw_plan =
      search.RawActions(static_cast<int64_t>(search.cem().horizon) * p.hosted_->model->config().frameskip);
  im.best_costs = search.best_costs();
  im.last_costs = search.last_costs();
  if (absl::Status st = CheckFinite(im.best_costs, "iteration"); !st.ok()) return st;
  return std::move(im);
}

absl::Status Imagination::RunJob(const std::shared_ptr<const HostedModel>& hosted,
                                 const RolloutProblem& problem, const CallContext& call, bool continuation,
                                 bool expect_next, ExpectedJob* expected, TimingsAcc* timings,
                                 int64_t* batched_with) {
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

}  // namespace sparseplan::server
