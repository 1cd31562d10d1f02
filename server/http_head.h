// HTTP/1.1 request heads as the listener sees them before any handler: where a head ends in a buffer,
// whether its framing headers can be trusted, and where its body ends. The listener reads heads and
// bodies itself (event-driven, with deadlines) and refuses what fails here before a worker is spent on it.
#ifndef SPARSEPLAN_SERVER_HTTP_HEAD_H_
#define SPARSEPLAN_SERVER_HTTP_HEAD_H_

#include <cstddef>
#include <optional>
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

// How many of the bytes after a checked head (`rest`) its body takes, once all of them are there: the
// Content-Length, or for Transfer-Encoding: chunked everything up to and including the empty line that
// ends the last chunk's trailers; 0 for a head with neither. std::nullopt while incomplete. Malformed
// chunk framing counts as complete at what is there (the handler's parser then refuses it).
// `scanned` (optional, in and out; start at 0): where the chunked scan resumes, so that a body read in
// many pieces is scanned once in all, not once per piece.
std::optional<size_t> BufferedBodyLength(std::string_view head, std::string_view rest,
                                         size_t* scanned = nullptr);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_HTTP_HEAD_H_
