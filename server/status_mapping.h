// Where internal absl::Status codes become transport codes: the HTTP status here, the gRPC status in
// server/grpc_status.h (ToGrpcStatus, apart so that this header needs no grpc++); the retry hint both
// transports carry; and the machine-readable details of a status (google.rpc.Status's `details`: a
// RetryInfo, a BadRequest field violation), read from the status in one place for every transport.
#ifndef SPARSEPLAN_SERVER_STATUS_MAPPING_H_
#define SPARSEPLAN_SERVER_STATUS_MAPPING_H_

#include <cstdint>
#include <string>

#include "absl/status/status.h"

namespace sparseplan::server {

// HTTP status for the JSON gateway: INVALID_ARGUMENT, OUT_OF_RANGE and FAILED_PRECONDITION 400,
// UNAUTHENTICATED 401, PERMISSION_DENIED 403, NOT_FOUND 404, ALREADY_EXISTS 409, RESOURCE_EXHAUSTED 429,
// CANCELLED 499, UNIMPLEMENTED 501, UNAVAILABLE 503, DEADLINE_EXCEEDED 504, OK 200, anything else 500.
int ToHttpStatus(absl::StatusCode code);

// Retry hints ride on the Status as a payload so both transports can emit them.
inline constexpr char kRetryAfterPayload[] = "sparseplan/retry-after-ms";
void SetRetryAfterMs(absl::Status& status, int64_t ms);
// -1 when absent.
int64_t RetryAfterMs(const absl::Status& status);

// What a status says for programs, beside its code and message (google.rpc.Status's details).
struct StatusDetails {
  // google.rpc.RetryInfo: the retry hint (RetryAfterMs; set on overload, RESOURCE_EXHAUSTED). -1: none.
  int64_t retry_delay_ms = -1;
  // google.rpc.BadRequest's one field violation, for INVALID_ARGUMENT and OUT_OF_RANGE whose message
  // names the field (FieldNamedBy, server/error_text.h): the field ("candidates.shape[1]") and what is
  // wrong with it (the rest of the message). Both empty when the message names no field.
  std::string field;
  std::string description;
};

// The details of `status` (none for OK).
StatusDetails DetailsOf(const absl::Status& status);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_STATUS_MAPPING_H_
