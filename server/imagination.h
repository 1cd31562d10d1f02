// Imagination: the engine side of a planning request, shared by the one-shot calls (Rank, Plan) and the
// Stream sessions. Two phases:
//   Prepare (cheap, no engine work): the drop ratio and CEM iterations fitted to a latency budget, the
//     token subset, the per-request work limit and admission against the deadline and the queue;
//   Run: the engine jobs through the batcher, a ranking pass or the CEM iterations of one MPC step
//     (core/plan/mpc_search.h: the same step MpcPlanner runs in process).
// A Stream session prepares under its lock (its selector advances) and runs without it.
#ifndef SPARSEPLAN_SERVER_IMAGINATION_H_
#define SPARSEPLAN_SERVER_IMAGINATION_H_

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "core/imagine/token_subset.h"
#include "core/plan/mpc_search.h"
#include "server/batcher.h"
#include "server/call_context.h"
#include "server/model_repository.h"
#include "server/request_decoder.h"

namespace sparseplan::server {

// The outcome of one imagination (ranking pass or CEM search).
struct Imagined {
  std::vector<float> costs;       // ranking: (K)
  std::vector<int> order;         // ranking: candidate indices, lowest cost first (stable)
  std::vector<float> plan;        // CEM: (H, fs*A) normalized mean
  std::vector<float> raw_plan;    // CEM: (H * fs, A) the same plan in raw action units (MpcSearch)
  std::vector<float> best_costs;  // CEM: per iteration
  std::vector<float> last_costs;  // CEM: (samples) the costs of the last iteration's candidates
  TokenSubset subset;
  bool single_token = false;  // a CLS-token model: the subset is its one token, no selector ran
  bool chosen_by_budget = false;
  int64_t predictor_calls = 0;
  int64_t batched_with = 0;
  int cem_iterations = 0;  // CEM: iterations run (fewer than asked when a latency budget cut them)
};

// What to imagine. The pointed-to buffers must outlive the request's Run.
struct ImagineRequest {
  std::shared_ptr<const HostedModel> hosted;
  RolloutContext context;  // its subset is chosen by Prepare
  DecodedSettings settings;
  std::span<const float> cls_attention;  // (P) of the newest frame, for the attention selector
  // Ranking: K given candidates (K, H, fs*A) normalized. Null: a CEM search.
  const float* candidates = nullptr;
  int K = 0, H = 0;
  // CEM: this step's seed (MpcStepSeed), warm start and pinned prefix (MpcSearchInputs).
  uint64_t cem_seed = 0;
  std::span<const float> warm_start, pinned;
};

// A prepared, admitted imagination. Not thread-safe.
class PreparedImagination {
 public:
  const TokenSubset& subset() const { return imagined_.subset; }

 private:
  friend class Imagination;
  std::shared_ptr<const HostedModel> hosted_;
  Imagined imagined_;
  RolloutProblem ranking_;             // ranking pass (costs into imagined_.costs)
  std::unique_ptr<MpcSearch> search_;  // CEM
  absl::Time budget_end_ = absl::InfiniteFuture();
};

struct ImaginationOptions {
  double default_drop_ratio = 0.5;  // when a request sets neither drop_ratio nor latency_budget_ms
  // Per-request work limit: a request whose imagination the model's cost model predicts to take longer
  // (all its CEM iterations, at the settings it runs with) is refused with RESOURCE_EXHAUSTED naming
  // the settings, before any of it is queued. <= 0: no limit.
  double max_request_seconds = 8.0;
};

// Thread-safe.
class Imagination {
 public:
  Imagination(const ImaginationOptions& options, Batcher& batcher) : options_(options), batcher_(batcher) {}

  // Fits the budget, chooses the subset (advancing `selector`; a CLS-token model's one token without it)
  // and admits the work: InvalidArgument for inputs the engine would refuse, ResourceExhausted over the
  // work limit or when the queue would make it late (with a retry hint), DeadlineExceeded when it would be
  // late even alone. Nothing is queued.
  absl::StatusOr<std::unique_ptr<PreparedImagination>> Prepare(const ImagineRequest& request,
                                                               TokenSelector& selector,
                                                               const CallContext& call) const;
  // Runs the engine jobs, waiting for each; a budgeted CEM search returns the plan it has once another
  // iteration would end past the budget. `expected`: the request's announced job (Batcher::Expect).
  absl::StatusOr<Imagined> Run(PreparedImagination& prepared, const CallContext& call, TimingsAcc* timings,
                               ExpectedJob* expected);

 private:
  // Admission of `own` predicted seconds of work (k x h x jobs at S of T tokens).
  absl::Status Admit(double own, int k, int h, int jobs, int S, int T, const CallContext& call) const;
  // One batcher job, waited for. `continuation`: a later job of an admitted request
  // (RolloutJob::continuation); `expect_next`: another job of this request follows this one.
  absl::Status RunJob(const std::shared_ptr<const HostedModel>& hosted, const RolloutProblem& problem,
                      const CallContext& call, bool continuation, bool expect_next, ExpectedJob* expected,
                      TimingsAcc* timings, int64_t* batched_with);

  ImaginationOptions options_;
  Batcher& batcher_;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_IMAGINATION_H_
