#include "server/admission.h"

namespace sparseplan::server {

absl::Status Admission::Admit(const std::string& presented_key, Role role, OnDrain on_drain) const {
  if (absl::Status st = auth_.Check(presented_key, role); !st.ok()) return st;
  if (!draining_) return absl::OkStatus();
  return absl::UnavailableError(on_drain == OnDrain::kRetry
                                    ? "server is draining; retry on another replica"
                                    : "server is draining; reconnect to another replica");
}

}  // namespace sparseplan::server
