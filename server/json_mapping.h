// The JSON forms the HTTP gateway speaks: protobuf messages in protobuf's JSON mapping (int64 as
// strings, bytes as base64, lowerCamelCase names; the proto names are accepted too) and statuses as
// google.rpc.Status-shaped objects. No HTTP here, so both directions are testable on their own.
#ifndef SPARSEPLAN_SERVER_JSON_MAPPING_H_
#define SPARSEPLAN_SERVER_JSON_MAPPING_H_

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "google/protobuf/message.h"

namespace sparseplan::server {

// Parses a request body strictly into `message`. INVALID_ARGUMENT "request body: ..." for an empty
// body, malformed JSON, unknown fields and wrong types; the parser's message names the field.
absl::Status ParseJsonBody(const std::string& body, google::protobuf::Message* message);

// `message` as JSON with every field printed (defaults too, so index 0 and cost 0 are explicit).
// INTERNAL if the message cannot be printed (it always can for the API's messages).
absl::StatusOr<std::string> PrintJson(const google::protobuf::Message& message);

// `status` as google.rpc.Status in protobuf's JSON mapping: {"code": <gRPC code number>, "message":
// "...", "details": [...]}, the details those of DetailsOf (server/status_mapping.h), each an Any:
//   {"@type": "type.googleapis.com/google.rpc.RetryInfo", "retryDelay": "1.500s"}   (a retry hint)
//   {"@type": "type.googleapis.com/google.rpc.BadRequest",
//    "fieldViolations": [{"field": "settings.alpha", "description": "..."}]}          (a named field)
// `details` is always present ([] without details).
std::string StatusJson(const absl::Status& status);

// A duration in milliseconds as protobuf's JSON mapping writes a google.protobuf.Duration: seconds with
// no fraction or with 3 digits ("2s", "1.500s", "0.010s"). REQUIRES: ms >= 0.
std::string DurationJson(int64_t ms);

// The Retry-After value for `status`: its retry hint in whole seconds, rounded up; -1 without a hint.
int64_t RetryAfterSeconds(const absl::Status& status);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_JSON_MAPPING_H_
