#include "server/http_connection.h"

#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>

namespace sparseplan::server::http {

Connection::~Connection() {
  if (ssl != nullptr) {
    if (handshaken) SSL_shutdown(ssl);  // best effort close_notify; the socket is non-blocking
    SSL_free(ssl);
  }
  if (fd >= 0) close(fd);
}

ssize_t ReadAvailable(Connection& c) {
  char chunk[16384];
  ssize_t total = 0;
  for (;;) {
    ssize_t n;
    if (c.ssl != nullptr) {
      n = SSL_read(c.ssl, chunk, sizeof(chunk));
      if (n <= 0) {
        const int err = SSL_get_error(c.ssl, static_cast<int>(n));
        if (err == SSL_ERROR_WANT_READ) return total;
        if (err == SSL_ERROR_WANT_WRITE) {
          c.want_write = true;
          return total;
        }
        return total > 0 ? total : -1;
      }
      c.want_write = false;
    } else {
      n = recv(c.fd, chunk, sizeof(chunk), 0);
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) return total;
      if (n <= 0) return total > 0 ? total : -1;
    }
    c.buf.append(chunk, static_cast<size_t>(n));
    total += n;
    if (c.ssl == nullptr && static_cast<size_t>(n) < sizeof(chunk)) return total;
  }
}

bool WaitFor(const Connection& c, bool write, absl::Time deadline) {
  for (;;) {
    const int64_t ms = absl::ToInt64Milliseconds(deadline - absl::Now());
    if (ms <= 0) return false;
    pollfd p{c.fd, static_cast<short>(write ? POLLOUT : POLLIN), 0};
    const int r = poll(&p, 1, static_cast<int>(std::min<int64_t>(ms, 1000)));
    if (r > 0) return (p.revents & (write ? POLLOUT : POLLIN)) != 0 || (p.revents & POLLHUP) != 0;
    if (r < 0 && errno != EINTR) return false;
  }
}

bool WriteAll(Connection& c, const char* data, size_t size, absl::Time deadline) {
  size_t done = 0;
  while (done < size) {
    if (c.ssl != nullptr) {
      const int n = SSL_write(c.ssl, data + done, static_cast<int>(std::min<size_t>(size - done, 1 << 20)));
      if (n > 0) {
        done += static_cast<size_t>(n);
        continue;
      }
      const int err = SSL_get_error(c.ssl, n);
      if (err != SSL_ERROR_WANT_WRITE && err != SSL_ERROR_WANT_READ) return false;
      if (!WaitFor(c, err == SSL_ERROR_WANT_WRITE, deadline)) return false;
    } else {
      const ssize_t n = send(c.fd, data + done, size - done, MSG_NOSIGNAL);
      if (n > 0) {
        done += static_cast<size_t>(n);
        continue;
      }
      if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) return false;
      if (!WaitFor(c, true, deadline)) return false;
    }
  }
  return true;
}

}  // namespace sparseplan::server::http
