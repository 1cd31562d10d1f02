// ReplyGate: holds unary replies back for a moment while the gRPC server begins its shutdown.
//
// Why: gRPC 1.51 ends a call whose metadata reaches the server after Shutdown has begun, but before
// its client has acted on the GOAWAY, with CANCELLED (grpc/grpc#41785) instead of UNAVAILABLE, a code
// that reads as the client's own cancellation. Closed-loop clients send their next call the moment a
// reply arrives, so a reply that leaves just before Shutdown invites exactly such a call. A drain closes
// the gate (replies, refusals included, wait in their handlers), lets calls already on the wire reach a
// handler, begins Shutdown, and opens the gate once the GOAWAY has had time to reach the clients: their
// next calls then find the listener closed and fail over with UNAVAILABLE.
// Thread safety: all methods may be called from any thread.
#ifndef SPARSEPLAN_SERVER_REPLY_GATE_H_
#define SPARSEPLAN_SERVER_REPLY_GATE_H_

#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"

namespace sparseplan::server {

class ReplyGate {
 public:
  // Replies wait in Pass from now until Open (or until `limit` has passed for each waiting reply).
  void Close() {
    absl::MutexLock lock(&mu_);
    closed_ = true;
  }
  void Open() {
    absl::MutexLock lock(&mu_);
    closed_ = false;
  }
  // Returns at once while the gate is open; otherwise when it opens, at the latest after `limit`.
  void Pass(absl::Duration limit = absl::Seconds(1)) {
    absl::MutexLock lock(&mu_);
    if (!closed_) return;
    auto open = [this]() ABSL_SHARED_LOCKS_REQUIRED(mu_) { return !closed_; };
    mu_.AwaitWithTimeout(absl::Condition(&open), limit);
  }

 private:
  absl::Mutex mu_;
  bool closed_ ABSL_GUARDED_BY(mu_) = false;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_REPLY_GATE_H_
