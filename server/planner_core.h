// PlannerCore: the transport-independent request handlers behind Planner.Rank / Plan / Stream.
// The gRPC services and the JSON gateway both call these, so behaviour, limits and errors are the
// same on every transport. The work is in three places: planner_one_shot.cc (Rank and Plan, one
// preamble), planner_stream.cc (Stream sessions: Open, Observe) and server/imagination.h (budget,
// admission and the engine jobs of both).
#ifndef SPARSEPLAN_SERVER_PLANNER_CORE_H_
#define SPARSEPLAN_SERVER_PLANNER_CORE_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "server/batcher.h"
#include "server/call_context.h"
#include "server/goal_cache.h"
#include "server/imagination.h"
#include "server/model_repository.h"
#include "server/request_decoder.h"
#include "server/session_store.h"
#include "sparseplan/v1/planner.pb.h"

namespace sparseplan::server {

struct PlannerCoreOptions {
  DecodeLimits limits;
  GoalCacheOptions goal_cache;     // Rank/Plan session_id: cached goal encodings
  ImaginationOptions imagination;  // the default drop ratio and the per-request work limit
};

// Thread-safe; each call blocks its caller until the answer is ready.
class PlannerCore {
 public:
  // Engine work goes through `batcher`; frames are encoded on the calling request's thread.
  PlannerCore(const PlannerCoreOptions& options, ModelRepository& models, Batcher& batcher,
              SessionStore& sessions);

  absl::StatusOr<v1::RankResponse> Rank(const v1::RankRequest& request, const CallContext& call);
  absl::StatusOr<v1::PlanResponse> Plan(const v1::PlanRequest& request, const CallContext& call);

  // Stream: opens (or re-opens, discarding old state) a session.
  absl::StatusOr<std::shared_ptr<Session>> Open(const v1::OpenSession& open, const CallContext& call,
                                                v1::SessionOpened* opened);
  // Stream: one observation in, one action chunk out. Calls on one session are sequential.
  absl::StatusOr<v1::ActionChunkReply> Observe(Session& session, const v1::StreamObservation& observation,
                                               const CallContext& call);
  void Close(Session& session) { sessions_.Remove(session); }

  ModelRepository& models() { return models_; }
  SessionStore& sessions() { return sessions_; }
  GoalCache& goal_cache() { return goal_cache_; }

  struct OneShot;  // a one-shot request's resolved model and settings, and its encoded inputs

 private:
  // The preamble of Rank and Plan, in two steps so that a call's own fields (Rank's candidates) are
  // checked between them, before any compute: Resolve checks the model, settings, history and session
  // id; Encode encodes the history and the goal (the goal's encoding from or into the goal cache when
  // the call has a session id).
  absl::Status ResolveOneShot(const v1::ModelRef& ref, const v1::PlanningSettings& settings,
                              const v1::History& history, const std::string& session_id, OneShot* out);
  absl::Status EncodeOneShot(const v1::History& history, const v1::Goal& goal, const std::string& session_id,
                             const CallContext& call, OneShot* out);

  PlannerCoreOptions options_;
  ModelRepository& models_;
  Batcher& batcher_;
  SessionStore& sessions_;
  GoalCache goal_cache_;
  Imagination imagination_;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_PLANNER_CORE_H_
