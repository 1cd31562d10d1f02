// ParseErrorInterceptor: a unary request whose bytes do not parse as its message type (garbage, a
// truncated message, a string field that is not UTF-8) gets INVALID_ARGUMENT with a message saying so.
//
// gRPC's generated handlers report such a request as INTERNAL with an empty message (the handler never
// runs), which reads like a server fault and tells the client nothing. The interceptor sees that the
// request message is missing after receive and rewrites only that status; every status a handler
// returns passes unchanged. Streaming calls are not intercepted: the Stream handler tells a message that
// does not parse from a half-close itself and ends the stream with INVALID_ARGUMENT (services.cc).
#ifndef SPARSEPLAN_SERVER_PARSE_ERROR_INTERCEPTOR_H_
#define SPARSEPLAN_SERVER_PARSE_ERROR_INTERCEPTOR_H_

#include <grpcpp/support/server_interceptor.h>

namespace sparseplan::server {

class ParseErrorInterceptorFactory : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  grpc::experimental::Interceptor* CreateServerInterceptor(grpc::experimental::ServerRpcInfo* info) override;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_PARSE_ERROR_INTERCEPTOR_H_
