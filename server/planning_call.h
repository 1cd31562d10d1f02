// Rank and Plan as every transport runs them: the PlannerCore handler, with what the call did noted in
// its RpcRecord (the gRPC services and the JSON gateway differ only in how the request arrives).
#ifndef SPARSEPLAN_SERVER_PLANNING_CALL_H_
#define SPARSEPLAN_SERVER_PLANNING_CALL_H_

#include "absl/status/statusor.h"
#include "server/call_record.h"
#include "server/planner_core.h"
#include "sparseplan/v1/planner.pb.h"

namespace sparseplan::server {

// Runs core.Rank(request, call) and notes in `record` the request's session id and model, how its goal
// was obtained (RpcRecord::goal_cache) and, on success, its queue and imagine time and drop ratio.
// Blocks and fails like PlannerCore::Rank. `call.goal_source` is ignored (the record gets it).
// Notes a reply's server timings (queue, imagine, encode) and its imagination's drop ratio in *record:
// Rank and Plan responses, and each answered Stream observation.
void NoteImagination(const v1::ServerTimings& timings, const v1::ImaginationReport& imagination,
                     RpcRecord* record);

absl::StatusOr<v1::RankResponse> RankCall(PlannerCore& core, const v1::RankRequest& request, CallContext call,
                                          RpcRecord* record);

// The same for core.Plan.
absl::StatusOr<v1::PlanResponse> PlanCall(PlannerCore& core, const v1::PlanRequest& request, CallContext call,
                                          RpcRecord* record);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_PLANNING_CALL_H_
