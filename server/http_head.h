// HTTP/1.1 request heads as the listener sees them before any handler: where a head ends in a buffer,
// and whether its framing headers can be trusted. The listener reads heads itself (event-driven, with a
// deadline) and refuses what fails here before a worker or a body byte is spent on it.
#ifndef SPARSEPLAN_SERVER_HTTP_HEAD_H_
#define SPARSEPLAN_SERVER_HTTP_HEAD_H_

#include <cstddef>
#include <string>
#include <string_view>

#include "absl/status/status.h"

namespace sparseplan::server {

// The length of the head (request line and headers, up to and including the empty line) at the start
// of `bytes`, or 0 while it is incomplete. Lines end in CRLF or a bare LF.
size_t RequestHeadLength(std::string_view bytes);

// Checks a complete head's framing: a request line of three parts; at most one distinct Content-Length,
// decimal digits only, at most `max_body_bytes` (RESOURCE_EXHAUSTED, HTTP 413, naming the limit);
// Transfer-Encoding only "chunked" and never together with Content-Length (the request-smuggling
// ambiguity). INVALID_ARGUMENT (HTTP 400) naming the header otherwise.
absl::Status CheckRequestHead(std::string_view head, size_t max_body_bytes);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_HTTP_HEAD_H_
