#include "server/planning_call.h"

#include <utility>

namespace sparseplan::server {
namespace {

// The log/metrics name of how a request's goal was obtained (nullptr: no session id).
const char* GoalCacheName(GoalSource source) {
  return source == GoalSource::kCacheHit ? "hit" : source == GoalSource::kCacheMiss ? "miss" : nullptr;
}

template <typename Request, typename Response>
absl::StatusOr<Response> RecordedCall(PlannerCore& core,
                                      absl::StatusOr<Response> (PlannerCore::*handler)(const Request&,
                                                                                       const CallContext&),
                                      const Request& request, CallContext call, RpcRecord* record) {
  record->session = request.session_id();
  record->model = request.model().name();
  GoalSource goal_source = GoalSource::kEncoded;
  call.goal_source = &goal_source;
  absl::StatusOr<Response> response = (core.*handler)(request, call);
  record->goal_cache = GoalCacheName(goal_source);
  if (response.ok()) NoteImagination(response->timings(), response->imagination(), record);
  return response;
}

}  // namespace

void NoteImagination(const v1::ServerTimings& timings, const v1::ImaginationReport& imagination,
                     RpcRecord* record) {
  record->queue_ms = timings.queue_ms();
  record->imagine_ms = timings.imagine_ms();
  record->encode_ms = timings.encode_ms();
  record->drop_ratio = imagination.drop_ratio();
}

absl::StatusOr<v1::RankResponse> RankCall(PlannerCore& core, const v1::RankRequest& request, CallContext call,
                                          RpcRecord* record) {
  return RecordedCall(core, &PlannerCore::Rank, request, std::move(call), record);
}

absl::StatusOr<v1::PlanResponse> PlanCall(PlannerCore& core, const v1::PlanRequest& request, CallContext call,
                                          RpcRecord* record) {
  return RecordedCall(core, &PlannerCore::Plan, request, std::move(call), record);
}

}  // namespace sparseplan::server
