// API-key authorization: separate keys for planning calls and for admin calls (Models.Load/Unload).
#ifndef SPARSEPLAN_SERVER_AUTH_H_
#define SPARSEPLAN_SERVER_AUTH_H_

#include <set>
#include <string>

#include "absl/status/status.h"

namespace sparseplan::server {

enum class Role { kPlanning, kAdmin };

// Keys travel in the "x-api-key" metadata entry (or "authorization: Bearer <key>").
struct AuthPolicy {
  std::set<std::string> planning_keys;  // empty: planning calls need no key (even with admin keys set)
  // Admin keys also allow planning. Empty: admin calls need a planning key when planning keys are set,
  // and no key only when neither set is configured (keys never leave Load/Unload anonymous).
  std::set<std::string> admin_keys;

  // OK, UNAUTHENTICATED (no key or unknown key) or PERMISSION_DENIED (a planning key on an admin call).
  // `presented` is the key the caller sent ("" when none).
  absl::Status Check(const std::string& presented, Role role) const;
};

// Extracts the key from an "x-api-key" value or an "authorization" value ("Bearer <key>").
std::string ExtractApiKey(const std::string& x_api_key, const std::string& authorization);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_AUTH_H_
