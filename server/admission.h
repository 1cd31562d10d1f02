// Admission: the checks every API call passes before its handler runs, the same on every transport and
// in this order: who is calling (the API key against the AuthPolicy), then whether this server still
// takes new calls (not draining).
#ifndef SPARSEPLAN_SERVER_ADMISSION_H_
#define SPARSEPLAN_SERVER_ADMISSION_H_

#include <atomic>
#include <string>

#include "absl/status/status.h"
#include "server/auth.h"

namespace sparseplan::server {

// Thread-safe. Borrows `auth` and `draining` (set by the server's drain), which must outlive it.
class Admission {
 public:
  // What a caller refused for draining should do next; it words the UNAVAILABLE message.
  enum class OnDrain {
    kRetry,      // a unary call: "server is draining; retry on another replica"
    kReconnect,  // a stream: "server is draining; reconnect to another replica"
  };

  Admission(const AuthPolicy& auth, const std::atomic<bool>& draining) : auth_(auth), draining_(draining) {}

  // OK; UNAUTHENTICATED or PERMISSION_DENIED as AuthPolicy::Check for `presented_key` (the key the
  // caller sent, "" none; see ExtractApiKey); else, while draining, UNAVAILABLE worded by `on_drain`.
  absl::Status Admit(const std::string& presented_key, Role role, OnDrain on_drain = OnDrain::kRetry) const;

  // The key check alone, for calls that are served while draining (gRPC's Models calls, which gRPC's
  // own shutdown ends).
  absl::Status Authorize(const std::string& presented_key, Role role) const {
    return auth_.Check(presented_key, role);
  }

  // True once the server has begun to refuse new calls (streams end between messages).
  bool draining() const { return draining_.load(); }

 private:
  const AuthPolicy& auth_;
  const std::atomic<bool>& draining_;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_ADMISSION_H_
