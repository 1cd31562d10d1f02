#include "server/call_context.h"

#include "absl/strings/str_cat.h"

namespace sparseplan::server {

absl::Status CheckCallLive(const CallContext& call, const char* stage) {
  // Deadline first: gRPC also reports a call whose deadline passed as cancelled.
  if (absl::Now() >= call.deadline) {
    return absl::DeadlineExceededError(absl::StrCat("deadline expired before ", stage, "; nothing was run"));
  }
  if (call.cancelled && call.cancelled()) {
    return absl::CancelledError(absl::StrCat("request cancelled before ", stage));
  }
  return absl::OkStatus();
}

}  // namespace sparseplan::server
