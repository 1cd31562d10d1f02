#include "server/auth.h"

#include <openssl/crypto.h>

namespace sparseplan::server {
namespace {

// Constant-time membership: every configured key is compared, so timing does not reveal prefixes.
bool Contains(const std::set<std::string>& keys, const std::string& key) {
  bool found = false;
  for (const std::string& k : keys) {
    if (k.size() == key.size() && CRYPTO_memcmp(k.data(), key.data(), k.size()) == 0) found = true;
  }
  return found;
}

}  // namespace

std::string ExtractApiKey(const std::string& x_api_key, const std::string& authorization) {
  if (!x_api_key.empty()) return x_api_key;
  constexpr char kBearer[] = "Bearer ";
  if (authorization.rfind(kBearer, 0) == 0) return authorization.substr(sizeof(kBearer) - 1);
  return "";
}

absl::Status AuthPolicy::Check(const std::string& presented, Role role) const {
  // Open: planning without planning keys; administration only when no key of any kind is configured.
  if (role == Role::kPlanning && planning_keys.empty()) return absl::OkStatus();
  if (role == Role::kAdmin && admin_keys.empty() && planning_keys.empty()) return absl::OkStatus();
  if (presented.empty()) {
    return absl::UnauthenticatedError("missing API key: send it as x-api-key (gRPC metadata or HTTP header)");
  }
  if (Contains(admin_keys, presented)) return absl::OkStatus();  // admin keys allow both roles
  if (role == Role::kPlanning && Contains(planning_keys, presented)) return absl::OkStatus();
  // A planning key on an admin call: with admin keys configured, known but not allowed; without any,
  // administration needs a planning key (configuring keys never leaves Load/Unload anonymous).
  if (role == Role::kAdmin && Contains(planning_keys, presented)) {
    if (admin_keys.empty()) return absl::OkStatus();
    return absl::PermissionDeniedError("this API key may plan but not administer models");
  }
  return absl::UnauthenticatedError("unknown API key");
}

}  // namespace sparseplan::server
