// RpcRecord: what the server notes about one finished call, on every transport (gRPC and the JSON
// gateway), for its log line and its metrics; and CallRecorder, which times a call and reports it.
#ifndef SPARSEPLAN_SERVER_CALL_RECORD_H_
#define SPARSEPLAN_SERVER_CALL_RECORD_H_

#include <chrono>
#include <functional>
#include <string>
#include <utility>

#include "absl/status/status.h"

namespace sparseplan::server {

// One finished call. Method names are those of the gRPC API ("Rank", "Stream", "Models.List", ...)
// whichever transport served the call; each answered observation of a Stream is a call of its own,
// "Stream.Observe" (metrics only: it is not a log line).
struct RpcRecord {
  const char* method;
  std::string peer, session, model;  // peer in gRPC's notation ("ipv4:127.0.0.1:5000"); "" unknown
  absl::StatusCode code;
  double total_ms = 0, queue_ms = 0, imagine_ms = 0;  // queue and imagine: 0 when nothing was imagined
  double encode_ms = 0;                               // 0 when nothing was encoded
  float drop_ratio = -1;                              // -1: nothing was imagined
  const char* goal_cache = nullptr;                   // Rank/Plan with a session id: "hit" or "miss"
};

// Called once per finished call (structured log line, metrics). Must be thread-safe: calls on every
// transport thread report through it.
using RpcObserver = std::function<void(const RpcRecord&)>;

// Times one call from its construction and reports its record once. Not thread-safe (one per call);
// borrows `observer`, which must outlive it.
class CallRecorder {
 public:
  // Starts the clock.
  CallRecorder(const char* method, std::string peer, const RpcObserver& observer)
      : start_(std::chrono::steady_clock::now()), observer_(observer) {
    record_.method = method;
    record_.peer = std::move(peer);
    record_.code = absl::StatusCode::kOk;
  }

  // The record being filled in (session, model, imagination figures).
  RpcRecord& record() { return record_; }

  // Sets the code and the time since construction, and hands the record to the observer (when set).
  // Call once, as the call ends.
  void Report(absl::StatusCode code);

 private:
  std::chrono::steady_clock::time_point start_;
  const RpcObserver& observer_;
  RpcRecord record_{};
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_CALL_RECORD_H_
