// HttpListener: one cpp-httplib server (plaintext or TLS) bound to host:port and serving on its own
// thread. The JSON gateway and the metrics endpoint each run one.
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
#include <thread>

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
  int threads = 8;                   // worker threads; an open keep-alive connection holds one
  bool keep_alive = true;            // false: one request per connection (no worker waits idle)
  size_t max_body_bytes = 64 << 20;  // larger request bodies are refused with HTTP 413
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
  // Stops accepting, lets running handlers return (idle keep-alive connections close within the
  // keep-alive timeout), joins the threads. Blocks; idempotent.
  void Stop();

 private:
  HttpListener() = default;

  std::unique_ptr<httplib::Server> server_;
  std::thread thread_;
  int port_ = 0;
  absl::Mutex stop_mu_;
  bool stopped_ ABSL_GUARDED_BY(stop_mu_) = false;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_HTTP_LISTENER_H_
