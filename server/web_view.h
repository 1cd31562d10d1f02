// The live web view's data: JSON snapshots of the models this server serves and of the Stream sessions
// it holds, for the page of server/web_view_page.h. The JSON gateway serves them (server/json_gateway.h):
//   GET /v1/view/sessions        ViewSessionsJson
//   GET /v1/view/sessions/{id}   ViewSessionJson
// Each session's state is copied under its lock; the rendering (PNG, percentiles, JSON) runs without it,
// so a page polling a session never delays its robot's next observation by more than that copy.
#ifndef SPARSEPLAN_SERVER_WEB_VIEW_H_
#define SPARSEPLAN_SERVER_WEB_VIEW_H_

#include <string>

#include "absl/status/statusor.h"
#include "server/model_repository.h"
#include "server/session_store.h"

namespace sparseplan::server {

// Sessions listed by ViewSessionsJson at most (the most recently used); sessionsHeld counts them all.
inline constexpr int kMaxViewedSessions = 200;

// {"models": [{"name", "version", "state", "imageSize", "numPatches", "source"}...],
//  "sessions": [{"id", "model", "version", "observations", "lastTimestep", "dropRatio",
//                "latencyMs": {"count", "p50", "p90", "p99"}, "idleSeconds", "imagining"}...],
//  "sessionsHeld": N}
// with lowerCamelCase names as the gateway's other answers; dropRatio is null before a session's first
// answered observation. Thread-safe.
std::string ViewSessionsJson(const SessionStore& sessions, const ModelRepository& models);

// One session in full: the fields of its ViewSessionsJson entry, "selector", "chunkSize", "plans", the
// recent latencies ("latencyMs": {"count", "p50", "p90", "p99", "recent": [...]}) and "latest": null
// before its first answered observation, else
//   {"timestep", "frame": {"width", "height", "png": <base64 PNG>} (null when not kept),
//    "tokens": {"grid": G, "total": P, "kept": [patch indices], "singleToken"},
//    "plan": {"kind": "ranking" | "cem", "costs": [...], "bestIndex", "cemIterations"},
//    "dropRatio", "chosenByBudget", "observedCost",
//    "timingsMs": {"queue", "decode", "encode", "imagine", "total"}}.
// A ranking's costs are the candidates' in the robot's order, bestIndex the one returned; a CEM plan's
// are the best cost of each iteration (bestIndex -1). NOT_FOUND naming `id` when this server holds no
// such session. Thread-safe.
absl::StatusOr<std::string> ViewSessionJson(const SessionStore& sessions, const std::string& id);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_WEB_VIEW_H_
