// ToGrpcStatus: the gRPC side of server/status_mapping.h (kept apart so that the transport-neutral
// server library needs no grpc++ headers).
#ifndef SPARSEPLAN_SERVER_GRPC_STATUS_H_
#define SPARSEPLAN_SERVER_GRPC_STATUS_H_

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"

namespace sparseplan::server {

// Same code and message. A retry hint set with SetRetryAfterMs travels as grpc-retry-pushback-ms
// (added to the context's trailing metadata by the service layer).
grpc::Status ToGrpcStatus(const absl::Status& status);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_GRPC_STATUS_H_
