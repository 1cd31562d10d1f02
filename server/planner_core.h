// PlannerCore: the transport-independent request handlers behind Planner.Rank / Plan / Stream.
// The gRPC services and the JSON gateway both call these, so behaviour, limits and errors are the
// same on every transport.
#ifndef SPARSEPLAN_SERVER_PLANNER_CORE_H_
#define SPARSEPLAN_SERVER_PLANNER_CORE_H_

#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "server/batcher.h"
#include "server/goal_cache.h"
#include "server/model_repository.h"
#include "server/request_decoder.h"
#include "server/session_store.h"
#include "core/imagine/token_subset.h"
#include "sparseplan/v1/planner.pb.h"

namespace sparseplan::server {

// How a one-shot request's goal was obtained (for the request's log line).
enum class GoalSource { kEncoded, kCacheHit, kCacheMiss };  // no session id / cached / encoded and cached

// Who is calling and until when.
struct CallContext {
  std::string client_id;                          // fairness key (peer address or session id)
  absl::Time deadline = absl::InfiniteFuture();
  std::function<bool()> cancelled;                // optional
  GoalSource* goal_source = nullptr;              // optional out: set by Rank and Plan
};

struct PlannerCoreOptions {
  DecodeLimits limits;
  double default_drop_ratio = 0.5;  // when a request sets neither drop_ratio nor latency_budget_ms
  GoalCacheOptions goal_cache;      // Rank/Plan session_id: cached goal encodings
  // Per-request work limit: a request whose imagination the model's cost model predicts to take longer
  // (all its CEM iterations, at the settings it runs with) is refused with RESOURCE_EXHAUSTED naming
  // the settings, before any of it is queued. <= 0: no limit.
  double max_request_seconds = 8.0;
};

// Server-side time accumulated by one request, in seconds.
struct TimingsAcc {
  double decode = 0, encode = 0, queue = 0, imagine = 0;
};

// The outcome of one imagination (ranking pass or CEM search).
struct Imagined {
  std::vector<float> costs;        // ranking: (K)
  std::vector<float> plan;         // CEM: (H, fs*A) normalized mean
  std::vector<float> best_costs;   // CEM: per iteration
  TokenSubset subset;
  bool single_token = false;       // a CLS-token model: the subset is its one token, no selector ran
  bool chosen_by_budget = false;
  int64_t predictor_calls = 0;
  int64_t batched_with = 0;
  int cem_iterations = 0;          // CEM: iterations run (fewer than asked when a latency budget cut them)
};

// Contiguous engine inputs of one request: the history window and the goal (normalized, encoded).
struct ContextBuffers {
  std::vector<float> visual;              // (F0, T, E), T = model.predictor_tokens() (P, or 1 for cls)
  std::vector<float> proprio;             // (F0, Pd)
  std::vector<float> actions;             // (F0 - 1, fs*A) normalized executed actions
  std::vector<float> goal_visual;         // (T, E)
  std::vector<float> goal_proprio;        // (Pd)
  std::shared_ptr<const EncodedGoal> shared_goal;  // when set, the goal instead of goal_visual/goal_proprio
  std::vector<float> last_cls_attention;  // (P) of the newest frame, for the attention selector
  int frames = 0;                         // F0

  // A view over these buffers (the subset is filled in by the planner). REQUIRES: *this outlives it.
  RolloutContext Context() const {
    RolloutContext c;
    c.history_frames = frames;
    c.history_visual = visual.data();
    c.history_proprio = proprio.data();
    c.history_actions = actions.empty() ? nullptr : actions.data();
    c.goal_visual = shared_goal ? shared_goal->visual.data() : goal_visual.data();
    c.goal_proprio = shared_goal ? shared_goal->proprio.data() : goal_proprio.data();
    return c;
  }
};

// Thread-safe; each call blocks its caller until the answer is ready.
class PlannerCore {
 public:
  // Engine work goes through `batcher`; frames are encoded on the calling request's thread.
  PlannerCore(const PlannerCoreOptions& options, ModelRepository& models, Batcher& batcher, SessionStore& sessions)
      : options_(options), models_(models), batcher_(batcher), sessions_(sessions), goal_cache_(options.goal_cache) {}

  absl::StatusOr<v1::RankResponse> Rank(const v1::RankRequest& request, const CallContext& call);
  absl::StatusOr<v1::PlanResponse> Plan(const v1::PlanRequest& request, const CallContext& call);

  // Stream: opens (or re-opens, discarding old state) a session.
  absl::StatusOr<std::shared_ptr<Session>> Open(const v1::OpenSession& open, const CallContext& call,
                                                v1::SessionOpened* opened);
  // Stream: one observation in, one action chunk out.
  absl::StatusOr<v1::ActionChunkReply> Observe(Session& session, const v1::StreamObservation& observation,
                                               const CallContext& call);
  void Close(Session& session) { sessions_.Remove(session); }

  ModelRepository& models() { return models_; }
  SessionStore& sessions() { return sessions_; }
  GoalCache& goal_cache() { return goal_cache_; }

 private:
  absl::StatusOr<Imagined> Imagine(const std::shared_ptr<const HostedModel>& hosted, RolloutContext context, const DecodedSettings& settings, TokenSelector& selector,
                                   std::span<const float> cls_attention, const float* candidates, int K, int H,
                                   std::span<const float> warm_start, std::span<const float> pinned,
                                   const CallContext& call, TimingsAcc* timings, ExpectedJob* expected);
  // Decodes, validates and encodes images with their proprio (one encoder call for all). A caller that
  // is gone by then (deadline, cancellation) gets its status and the encoder is not run.
  absl::StatusOr<std::vector<EncodedFrame>> EncodeImages(const WorldModel& model,
                                                         const std::vector<const v1::Image*>& images,
                                                         const std::vector<const google::protobuf::RepeatedField<float>*>& proprio,
                                                         const std::vector<std::string>& fields,
                                                         const CallContext& call, TimingsAcc* timings);
  // Decodes and encodes a one-shot request's history and goal into *out (Rank and Plan). With a
  // session id, the goal's encoding comes from (or goes to) the goal cache.
  absl::Status EncodeOneShot(const std::shared_ptr<const HostedModel>& hosted, const v1::History& history,
                             const v1::Goal& goal, const std::string& session_id, const CallContext& call,
                             TimingsAcc* timings, ContextBuffers* out);
  // One batcher job, waited for. `continuation`: a later job of a request the batcher already
  // admitted (see RolloutJob::continuation).
  // `expected`: the request's announced job (fulfilled by this one); `expect_next`: another job of
  // this request follows as soon as this one completes.
  absl::Status RunJob(const std::shared_ptr<const HostedModel>& hosted, const RolloutProblem& problem,
                      const CallContext& call, bool continuation, bool expect_next, ExpectedJob* expected,
                      TimingsAcc* timings, int64_t* batched_with);

  PlannerCoreOptions options_;
  ModelRepository& models_;
  Batcher& batcher_;
  SessionStore& sessions_;
  GoalCache goal_cache_;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_PLANNER_CORE_H_
