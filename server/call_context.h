// A planning call as the planner sees it on every transport: who calls, until when, whether it is still
// wanted, and the server-side time it has accumulated.
#ifndef SPARSEPLAN_SERVER_CALL_CONTEXT_H_
#define SPARSEPLAN_SERVER_CALL_CONTEXT_H_

#include <chrono>
#include <functional>
#include <string>

#include "absl/status/status.h"
#include "absl/time/time.h"

namespace sparseplan::server {

// How a one-shot request's goal was obtained (for the request's log line).
enum class GoalSource { kEncoded, kCacheHit, kCacheMiss };  // no session id / cached / encoded and cached

// Who is calling and until when.
struct CallContext {
  std::string client_id;  // fairness key (peer address or session id)
  absl::Time deadline = absl::InfiniteFuture();
  std::function<bool()> cancelled;    // optional
  GoalSource* goal_source = nullptr;  // optional out: set by Rank and Plan
};

// Work for a caller that has gone (deadline passed, call cancelled) is not started: DeadlineExceeded or
// Cancelled naming `stage`, the compute that was skipped; OK otherwise.
absl::Status CheckCallLive(const CallContext& call, const char* stage);

using Clock = std::chrono::steady_clock;

// Seconds from t0 to now on Clock.
inline double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Server-side time accumulated by one request, in seconds.
struct TimingsAcc {
  double decode = 0, encode = 0, queue = 0, imagine = 0;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_CALL_CONTEXT_H_
