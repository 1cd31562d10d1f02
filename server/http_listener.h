// HttpListener: an HTTP/1.1 listener (plaintext or TLS) bound to host:port, with cpp-httplib's routing
// and request handling behind its own connection handling. The JSON gateway and the metrics endpoint
// each run one.
//
// Connections are read event-driven until a request head is complete: one thread polls every
// connection that is handshaking, sending a head or idle between keep-alive requests, under a deadline
// (header_timeout_s from the first byte, keep_alive_timeout_s while idle), so slow or idle clients
// hold no worker thread. A complete head is checked (CheckRequestHead: framing, Content-Length against
// max_body_bytes) and refused from there with 400/413 before a worker or any body byte is spent. The
// poll thread then reads the body too (Content-Length or chunked, within read_timeout_s of the head; 408
// after it), so a client that trickles its body holds no worker either; a complete request goes to a
// worker, which routes and answers from what was read, answers a pipelined next request that is also
// complete, and hands the connection back to the poll thread.
//
// httplib.h stays out of this header on purpose: Debian's cpp-httplib is a compiled library built with
// CPPHTTPLIB_OPENSSL_SUPPORT (and more), and every file that includes httplib.h must see the same
// defines (pkg-config gives them; sparseplan_server_lib passes them on), or the class layouts differ.
#ifndef SPARSEPLAN_SERVER_HTTP_LISTENER_H_
#define SPARSEPLAN_SERVER_HTTP_LISTENER_H_

#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "server/tls_options.h"

namespace httplib {
class Server;
}

namespace sparseplan::server {

struct HttpListenerOptions {
  std::string listen;                // host:port, IPv6 hosts in brackets; port 0 picks a free port
  std::string flag = "listen";       // the option that set `listen`, for error messages
  TlsOptions tls;                    // cert_file empty: plaintext
  int threads = 8;                   // worker threads: requests handled at once
  bool keep_alive = true;            // false: one request per connection
  size_t max_body_bytes = 64 << 20;  // larger request bodies are refused with HTTP 413, unread
  double header_timeout_s = 10;      // from a head's first byte (or a TLS connection's start) to its end
  double keep_alive_timeout_s = 5;   // an idle connection between requests is closed after this
  double read_timeout_s = 30;        // a request's body must arrive within this after its head (408)
  int max_connections = 1024;        // open connections; beyond it new ones are closed at once
  size_t max_head_bytes = 64 << 10;  // a longer request head is refused with HTTP 431
  int max_requests_per_connection = 1000;
  // The body of answers the listener writes itself (bad head, over-size body, head timeout), from the
  // status: {content type, body}. Default: the message as text/plain.
  std::function<std::pair<std::string, std::string>(const absl::Status&)> error_body;
};

// Splits "host:port" ("[::1]:80" for IPv6). InvalidArgument naming `flag` when malformed.
absl::Status ParseHostPort(const std::string& host_port, const std::string& flag, std::string* host,
                           int* port);

// Thread-safe: Stop may be called from any thread, concurrently with serving.
class HttpListener {
 public:
  // Installs routes on the underlying server before it starts accepting.
  using RouteInstaller = std::function<void(httplib::Server&)>;

  // Binds, installs routes and returns once the accept thread is serving. InvalidArgument for a bad
  // address or unusable TLS files (naming the flag), Unavailable when the port cannot be bound.
  static absl::StatusOr<std::unique_ptr<HttpListener>> Start(const HttpListenerOptions& options,
                                                             const RouteInstaller& install);
  ~HttpListener();  // Stop()

  // The bound port (the chosen one when the options asked for port 0).
  int port() const { return port_; }
  // Stops accepting, closes idle and half-read connections, lets running handlers answer (their
  // connections then close), joins the threads. Blocks; idempotent.
  void Stop();

  struct Impl;  // http_listener.cc

 private:
  HttpListener() = default;

  std::unique_ptr<Impl> impl_;
  int port_ = 0;
  absl::Mutex stop_mu_;
  bool stopped_ ABSL_GUARDED_BY(stop_mu_) = false;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_HTTP_LISTENER_H_
