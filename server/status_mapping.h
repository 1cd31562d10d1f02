// Where internal absl::Status codes become transport codes: the HTTP status here, the gRPC status in
// server/grpc_status.h (ToGrpcStatus, apart so that this header needs no grpc++); and the retry hint
// both transports carry.
#ifndef SPARSEPLAN_SERVER_STATUS_MAPPING_H_
#define SPARSEPLAN_SERVER_STATUS_MAPPING_H_

#include <cstdint>

#include "absl/status/status.h"

namespace sparseplan::server {

// HTTP status for the JSON gateway: INVALID_ARGUMENT 400, UNAUTHENTICATED 401, PERMISSION_DENIED 403,
// NOT_FOUND 404, FAILED_PRECONDITION 412, RESOURCE_EXHAUSTED 429, CANCELLED 499, UNAVAILABLE 503,
// DEADLINE_EXCEEDED 504, OK 200, anything else 500.
int ToHttpStatus(absl::StatusCode code);

// Retry hints ride on the Status as a payload so both transports can emit them.
inline constexpr char kRetryAfterPayload[] = "sparseplan/retry-after-ms";
void SetRetryAfterMs(absl::Status& status, int64_t ms);
// -1 when absent.
int64_t RetryAfterMs(const absl::Status& status);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_STATUS_MAPPING_H_
