// One HTTP client connection of HttpListener (http_listener.cc) and its I/O: a socket, optionally TLS,
// with the bytes read and not yet consumed, and httplib's Stream view of it for one request. Internal
// to the listener; it includes httplib.h, so only server/ sources built with cpp-httplib's defines
// include it.
#ifndef SPARSEPLAN_SERVER_HTTP_CONNECTION_H_
#define SPARSEPLAN_SERVER_HTTP_CONNECTION_H_

#include <openssl/ssl.h>
#include <sys/types.h>

#include <algorithm>
#include <cstring>
#include <string>

#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "httplib.h"

namespace sparseplan::server::http {

// One client connection. Owned by the poll thread while it waits for a head, by one worker while a
// request is handled.
struct Connection {
  int fd = -1;
  SSL* ssl = nullptr;
  bool handshaken = false;     // TLS: the handshake is done (always true for plaintext)
  bool want_write = false;     // TLS: the handshake or a read waits for the socket to be writable
  std::string buf;             // bytes read and not yet consumed by a request
  bool started = false;        // a head (or the TLS handshake) is under way: header_timeout_s applies
  bool awaiting_body = false;  // a sound head is complete and its body is arriving: read_timeout_s applies
  size_t body_scanned = 0;     // a chunked body's scan so far (BufferedBodyLength)
  absl::Time deadline;
  std::string peer_ip, local_ip;
  int peer_port = 0, local_port = 0;
  int requests = 0;

  ~Connection();  // frees the TLS state, closes the socket
};

// Reads what is available without blocking into c.buf: > 0 bytes read, 0 when it would block, -1 when
// the peer closed or the connection failed.
ssize_t ReadAvailable(Connection& c);

// Waits until c.fd is readable (or writable); false at the deadline or on an error.
bool WaitFor(const Connection& c, bool write, absl::Time deadline);

// Writes all of [data, data + size) with a deadline; false if it could not.
bool WriteAll(Connection& c, const char* data, size_t size, absl::Time deadline);

// httplib's view of a connection during one request: reads come from what the poll thread (or an
// earlier request) left in c.buf, then from the socket until `read_deadline`; what is read past the
// request stays in c.buf for the next one.
class ConnectionStream : public httplib::Stream {
 public:
  ConnectionStream(Connection& c, absl::Duration write_timeout) : c_(c), write_timeout_(write_timeout) {}
  void set_read_deadline(absl::Time t) { read_deadline_ = t; }

  bool is_readable() const override {
    return pos_ < c_.buf.size() || (c_.ssl != nullptr && SSL_pending(c_.ssl) > 0) ||
           WaitFor(c_, false, read_deadline_);
  }
  bool is_writable() const override { return WaitFor(c_, true, absl::Now() + write_timeout_); }

  ssize_t read(char* ptr, size_t size) override {
    while (pos_ >= c_.buf.size()) {
      Compact();
      const ssize_t n = ReadAvailable(c_);
      if (n < 0) return -1;
      if (n == 0 && !WaitFor(c_, c_.want_write, read_deadline_)) return -1;
    }
    const size_t n = std::min(size, c_.buf.size() - pos_);
    std::memcpy(ptr, c_.buf.data() + pos_, n);
    pos_ += n;
    return static_cast<ssize_t>(n);
  }
  ssize_t write(const char* ptr, size_t size) override {
    return WriteAll(c_, ptr, size, absl::Now() + write_timeout_) ? static_cast<ssize_t>(size) : -1;
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.peer_ip;
    port = c_.peer_port;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.local_ip;
    port = c_.local_port;
  }
  socket_t socket() const override { return c_.fd; }

  // Drops the consumed bytes from c.buf (what remains is the start of the next request).
  void Compact() {
    c_.buf.erase(0, pos_);
    pos_ = 0;
  }

 private:
  Connection& c_;
  absl::Duration write_timeout_;
  absl::Time read_deadline_ = absl::InfiniteFuture();
  size_t pos_ = 0;
};

}  // namespace sparseplan::server::http

#endif  // SPARSEPLAN_SERVER_HTTP_CONNECTION_H_
