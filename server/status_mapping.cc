#include "server/status_mapping.h"

#include <string>
#include <string_view>

#include "absl/strings/cord.h"
#include "absl/strings/numbers.h"
#include "server/error_text.h"

namespace sparseplan::server {

int ToHttpStatus(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kOk:
      return 200;
    case absl::StatusCode::kInvalidArgument:
      return 400;
    case absl::StatusCode::kOutOfRange:
      return 400;
    case absl::StatusCode::kUnauthenticated:
      return 401;
    case absl::StatusCode::kPermissionDenied:
      return 403;
    case absl::StatusCode::kNotFound:
      return 404;
    case absl::StatusCode::kAlreadyExists:
      return 409;
    case absl::StatusCode::kFailedPrecondition:
      return 400;  // google.rpc's mapping (412 is HTTP's own precondition: If-Match and the like)
    case absl::StatusCode::kResourceExhausted:
      return 429;
    case absl::StatusCode::kCancelled:
      return 499;
    case absl::StatusCode::kUnimplemented:
      return 501;
    case absl::StatusCode::kUnavailable:
      return 503;
    case absl::StatusCode::kDeadlineExceeded:
      return 504;
    default:
      return 500;
  }
}

void SetRetryAfterMs(absl::Status& status, int64_t ms) {
  status.SetPayload(kRetryAfterPayload, absl::Cord(std::to_string(ms)));
}

int64_t RetryAfterMs(const absl::Status& status) {
  auto payload = status.GetPayload(kRetryAfterPayload);
  int64_t ms = -1;
  if (payload && absl::SimpleAtoi(std::string(*payload), &ms)) return ms;
  return -1;
}

StatusDetails DetailsOf(const absl::Status& status) {
  StatusDetails details;
  if (status.ok()) return details;
  details.retry_delay_ms = RetryAfterMs(status);
  if (status.code() == absl::StatusCode::kInvalidArgument || status.code() == absl::StatusCode::kOutOfRange) {
    const FieldAndProblem named =
        FieldNamedBy(std::string_view(status.message().data(), status.message().size()));
    details.field = std::string(named.field);
    details.description = std::string(named.problem);
  }
  return details;
}

}  // namespace sparseplan::server
