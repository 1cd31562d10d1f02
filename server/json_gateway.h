// JsonGateway: the Planner and Models APIs over HTTP/1.1, with protobuf's JSON mapping, and the live
// web view.
//
//   POST /v1/planner:rank          RankRequest -> RankResponse            PlannerCore::Rank
//   POST /v1/planner:plan          PlanRequest -> PlanResponse            PlannerCore::Plan
//   GET  /v1/models                -> ListModelsResponse
//   GET  /v1/models/{name}         -> ModelDescription (query: ?version=V; default the latest)
//   POST /v1/models:load           LoadModelRequest -> ModelDescription   admin
//   POST /v1/models:unload         UnloadModelRequest -> UnloadModelResponse  admin
//   GET  /view                     the web view's page (server/web_view_page.h); no key (it holds no data)
//   GET  /v1/view/sessions         models and sessions (server/web_view.h)  planning key
//   GET  /v1/view/sessions/{id}    one session: latest frame, kept tokens, costs, latencies  planning key
//
// Calls run the same in-process handlers as the gRPC services (server/planning_call.h,
// server/model_description.h) after the same admission (server/admission.h: API keys as x-api-key or
// Authorization: Bearer, then draining), with the same limits and statuses, so a request fails the
// same way on both transports. The view's JSON needs the same keys but is no API call: it is served
// while draining and makes no record (no log line, no metrics), since an open page polls twice a second.
// Bodies are parsed strictly (unknown fields and malformed JSON are INVALID_ARGUMENT); responses
// print every field, defaults included. Errors are google.rpc.Status in JSON (StatusJson,
// server/json_mapping.h: {"code": <gRPC code>, "message": "...", "details": [...]}) under the HTTP code
// of ToHttpStatus, with Retry-After (whole seconds, rounded up) when the status carries a retry hint.
// X-Deadline-Ms: <ms> sets a deadline relative to receipt. Stream is gRPC-only (501 over HTTP).
#ifndef SPARSEPLAN_SERVER_JSON_GATEWAY_H_
#define SPARSEPLAN_SERVER_JSON_GATEWAY_H_

#include <atomic>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "server/admission.h"
#include "server/call_record.h"
#include "server/http_listener.h"
#include "server/model_repository.h"
#include "server/planner_core.h"

namespace httplib {
class Server;
struct Request;
struct Response;
}  // namespace httplib

namespace sparseplan::server {

// Thread-safe; each call is served on one of the listener's worker threads.
class JsonGateway {
 public:
  // Serves on options.listen. The borrowed objects must outlive the gateway; `observer` gets one
  // record per API call (method names as in the gRPC services: "Rank", "Models.List", ...).
  // Errors as HttpListener::Start.
  static absl::StatusOr<std::unique_ptr<JsonGateway>> Start(const HttpListenerOptions& options,
                                                            PlannerCore& core, ModelRepository& models,
                                                            const Admission& admission, RpcObserver observer);
  ~JsonGateway();  // Shutdown(now)

  int port() const { return listener_->port(); }

  // Drain: waits until the calls in flight have finished or `deadline` has passed, cancels what still
  // runs (its queued jobs end CANCELLED), then stops the listener. Calls that arrive meanwhile get
  // 503 once the admission reports draining. Blocks; idempotent.
  void Shutdown(absl::Time deadline);

 private:
  // What a route does once the call is admitted: fills the record and returns the response JSON.
  using CallBody = std::function<absl::StatusOr<std::string>(const CallContext&, RpcRecord*)>;

  JsonGateway(PlannerCore& core, ModelRepository& models, const Admission& admission, RpcObserver observer)
      : core_(core), models_(models), admission_(admission), observer_(std::move(observer)) {}
  void Install(httplib::Server& server);
  // Admission, query and deadline checks, then `body`; writes the answer or the error, reports the call.
  void Serve(const char* method, Role role, const char* allowed_query, const httplib::Request& req,
             httplib::Response& res, const CallBody& body);

  // The web view's JSON: the key check (planning keys, as GET /v1/models), then `body`; no record.
  void ServeView(const httplib::Request& req, httplib::Response& res,
                 const std::function<absl::StatusOr<std::string>()>& body);

  PlannerCore& core_;
  ModelRepository& models_;
  const Admission& admission_;
  RpcObserver observer_;
  std::atomic<bool> cancel_all_{false};  // set when the drain grace has run out
  absl::Mutex mu_;
  int in_flight_ ABSL_GUARDED_BY(mu_) = 0;
  std::unique_ptr<HttpListener> listener_;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_JSON_GATEWAY_H_
