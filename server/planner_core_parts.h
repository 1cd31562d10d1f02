// What PlannerCore's one-shot calls (planner_one_shot.cc) and Stream sessions (planner_stream.cc) share:
// the request checks and the reply's parts. Internal to server/.
#ifndef SPARSEPLAN_SERVER_PLANNER_CORE_PARTS_H_
#define SPARSEPLAN_SERVER_PLANNER_CORE_PARTS_H_

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "server/call_context.h"
#include "server/imagination.h"
#include "server/model_repository.h"
#include "server/request_decoder.h"
#include "sparseplan/v1/planner.pb.h"

namespace sparseplan::server {

// The reply's server timings: the accumulated stages and the total since `start`.
void FillTimings(const TimingsAcc& t, Clock::time_point start, v1::ServerTimings* out);
// tokens_total is T, the model's tokens per frame (P patches, or 1 for a CLS-token model); the selector
// is the one that chose the subset ("full" on a CLS-token model, whatever the request asked for).
void FillReport(const Imagined& im, const DecodedSettings& s, int T, v1::ImaginationReport* out);
// A chunk of `rows` raw actions (rows x A) numbered from `start`, with its cost and candidate index (-1:
// CEM).
void SetChunk(int64_t start, const float* raw, int64_t rows, int A, float cost, int index,
              v1::ActionChunk* c);
// A CEM plan's chunk: the first `rows` raw actions of im.raw_plan, with the last iteration's best cost.
// REQUIRES: rows <= H * frameskip.
void SetPlanChunk(int64_t start, const WorldModel& model, const Imagined& im, int64_t rows,
                  v1::ActionChunk* c);
// A ranking's chunk: the first `rows` raw actions of the lowest-cost candidate as the client sent it
// (candidates: K x H*fs x A raw), with its cost and index. REQUIRES: im is a ranking (im.order not empty).
void SetBestCandidateChunk(int64_t start, const WorldModel& model, const Imagined& im,
                           const v1::FloatArray& candidates, int64_t rows, v1::ActionChunk* c);
// The hosted model a request names ("default" when the name is empty): NotFound naming it otherwise.
absl::StatusOr<std::shared_ptr<const HostedModel>> GetModel(ModelRepository& models, const v1::ModelRef& ref);
// Validates a History's observation count and timesteps (the same rule for Rank, Plan and Stream: the
// model's frames are frameskip steps apart); `field` names it ("history", "open.history").
absl::Status CheckHistory(const v1::History& history, int num_hist, int frameskip, const std::string& field);
// A session id (Rank/Plan session_id, Stream open.session_id, named by `field`): at most 128 bytes.
absl::Status CheckSessionId(const std::string& session_id, const std::string& field);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_PLANNER_CORE_PARTS_H_
