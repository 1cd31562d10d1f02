#include "server/http_listener.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <openssl/ssl.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstring>
#include <mutex>
#include <thread>
#include <tuple>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "httplib.h"
#include "server/http_connection.h"
#include "server/http_head.h"
#include "server/openssl_context.h"

namespace sparseplan::server {
namespace {

// A chunked body's framing (size lines, line ends) on top of max_body_bytes of data before the listener
// refuses it unread further: 64 KiB plus 1/64 of the limit (chunks of 1 KiB and more fit).
size_t ChunkFramingSlack(size_t max_body_bytes) { return (64 << 10) + max_body_bytes / 64; }

}  // namespace

absl::Status ParseHostPort(const std::string& host_port, const std::string& flag, std::string* host,
                           int* port) {
  const size_t colon = host_port.rfind(':');
  auto bad = [&] {
    return absl::InvalidArgumentError(absl::StrCat(flag, ": expected host:port, got '", host_port, "'"));
  };
  if (colon == std::string::npos || colon == 0) return bad();
  *host = host_port.substr(0, colon);
  if (host->front() == '[') {
    if (host->size() < 3 || host->back() != ']') return bad();
    *host = host->substr(1, host->size() - 2);
  } else if (host->find(':') != std::string::npos) {
    return bad();  // a bare IPv6 address is ambiguous: it needs brackets
  }
  if (!absl::SimpleAtoi(host_port.substr(colon + 1), port) || *port < 0 || *port > 65535) {
    return absl::InvalidArgumentError(
        absl::StrCat(flag, ": port '", host_port.substr(colon + 1), "' is not a number in 0..65535"));
  }
  return absl::OkStatus();
}

namespace {

// httplib's request handling (parse, route, answer) on a Stream of ours.
class RouteServer : public httplib::Server {
 public:
  using httplib::Server::process_request;
};

// The HTTP status of a head that CheckRequestHead refused: 413 for a body over the limit, else 400.
int HeadRefusalHttp(const absl::Status& st) {
  return st.code() == absl::StatusCode::kResourceExhausted ? 413 : 400;
}

const char* Reason(int http) {
  switch (http) {
    case 400:
      return "Bad Request";
    case 408:
      return "Request Timeout";
    case 413:
      return "Payload Too Large";
    case 431:
      return "Request Header Fields Too Large";
    case 503:
      return "Service Unavailable";
    default:
      return "Error";
  }
}

std::string Address(const sockaddr_storage& a, int* port) {
  char text[INET6_ADDRSTRLEN] = "";
  if (a.ss_family == AF_INET6) {
    const auto* v6 = reinterpret_cast<const sockaddr_in6*>(&a);
    inet_ntop(AF_INET6, &v6->sin6_addr, text, sizeof(text));
    *port = ntohs(v6->sin6_port);
  } else {
    const auto* v4 = reinterpret_cast<const sockaddr_in*>(&a);
    inet_ntop(AF_INET, &v4->sin_addr, text, sizeof(text));
    *port = ntohs(v4->sin_port);
  }
  return text;
}

}  // namespace

using http::Connection;
using http::ConnectionStream;
using http::ReadAvailable;
using http::WaitFor;
using http::WriteAll;

struct HttpListener::Impl {
  HttpListenerOptions options;
  RouteServer routes;
  SSL_CTX* ssl_ctx = nullptr;
  int listen_fd = -1;
  int wake[2] = {-1, -1};
  std::atomic<bool> stopping{false};
  std::atomic<int> open{0};  // connections, wherever they are
  std::unique_ptr<httplib::ThreadPool> workers;
  std::thread poller;
  absl::Mutex mu;
  std::vector<std::unique_ptr<Connection>> returned ABSL_GUARDED_BY(mu);  // from workers, keep-alive

  ~Impl() {
    if (listen_fd >= 0) close(listen_fd);
    for (int fd : wake) {
      if (fd >= 0) close(fd);
    }
    if (ssl_ctx != nullptr) SSL_CTX_free(ssl_ctx);
  }

  void Wake() {
    const char b = 1;
    [[maybe_unused]] ssize_t n = ::write(wake[1], &b, 1);
  }

  // A connection is gone: its count goes with it.
  void Drop(std::unique_ptr<Connection> c) {
    if (c) --open;
  }

  // Answers `status` from outside httplib (bad head, timeout) and lets the connection go.
  void Refuse(std::unique_ptr<Connection> c, const absl::Status& status, int http) {
    std::string type = "text/plain; charset=utf-8", body = std::string(status.message()) + "\n";
    if (options.error_body) std::tie(type, body) = options.error_body(status);
    const std::string response =
        absl::StrCat("HTTP/1.1 ", http, " ", Reason(http), "\r\nContent-Type: ", type,
                     "\r\nContent-Length: ", body.size(), "\r\nConnection: close\r\n\r\n", body);
    if (c->handshaken) WriteAll(*c, response.data(), response.size(), absl::Now() + absl::Seconds(1));
    Drop(std::move(c));
  }

  // Handshakes and reads what is there; hands a complete, sound head to a worker. False when the
  // connection was handed off or closed (it has left `c`).
  bool Progress(std::unique_ptr<Connection>& c) {
    if (c->ssl != nullptr && !c->handshaken) {
      const int r = SSL_do_handshake(c->ssl);
      if (r == 1) {
        c->handshaken = true;
        c->want_write = false;
      } else {
        const int err = SSL_get_error(c->ssl, r);
        if (err != SSL_ERROR_WANT_READ && err != SSL_ERROR_WANT_WRITE) {
          Drop(std::move(c));
          return false;
        }
        c->want_write = err == SSL_ERROR_WANT_WRITE;
        return true;
      }
    }
    const ssize_t n = ReadAvailable(*c);
    if (n < 0) {
      Drop(std::move(c));
      return false;
    }
    if (!c->started && !c->buf.empty()) {
      c->started = true;
      c->deadline = absl::Now() + absl::Seconds(options.header_timeout_s);
    }
    const size_t head = RequestHeadLength(c->buf);
    if (head == 0) {
      if (c->buf.size() > options.max_head_bytes) {
        Refuse(std::move(c),
               absl::InvalidArgumentError(
                   absl::StrCat("request head: longer than ", options.max_head_bytes, " bytes")),
               431);
        return false;
      }
      return true;
    }
    const std::string_view head_text = std::string_view(c->buf).substr(0, head);
    if (absl::Status st = CheckRequestHead(head_text, options.max_body_bytes); !st.ok()) {
      Refuse(std::move(c), st, HeadRefusalHttp(st));
      return false;
    }
    // The body is read here too, so a client that trickles it holds no worker either.
    if (!BufferedBodyLength(head_text, std::string_view(c->buf).substr(head), &c->body_scanned).has_value()) {
      if (c->buf.size() - head >
          options.max_body_bytes + ChunkFramingSlack(options.max_body_bytes)) {  // a chunked body too long
        Refuse(std::move(c),
               absl::ResourceExhaustedError(
                   absl::StrCat("request body: larger than the limit of ", options.max_body_bytes, " bytes")),
               413);
        return false;
      }
      if (!c->awaiting_body) {
        c->awaiting_body = true;
        c->deadline = absl::Now() + absl::Seconds(options.read_timeout_s);
      }
      return true;
    }
    c->awaiting_body = false;
    c->body_scanned = 0;
    auto shared = std::make_shared<std::unique_ptr<Connection>>(std::move(c));
    workers->enqueue([this, shared] { Serve(std::move(*shared)); });
    return false;
  }

  void Poll() {
    std::vector<std::unique_ptr<Connection>> waiting;
    std::vector<pollfd> fds;
    while (!stopping) {
      std::vector<std::unique_ptr<Connection>> back;
      {
        absl::MutexLock lock(&mu);
        back.swap(returned);
      }
      for (auto& c : back) {
        c->started = !c->buf.empty();
        c->deadline =
            absl::Now() + absl::Seconds(c->started ? options.header_timeout_s : options.keep_alive_timeout_s);
        if (Progress(c)) waiting.push_back(std::move(c));  // a pipelined head may be complete already
      }
      fds.assign({{listen_fd, POLLIN, 0}, {wake[0], POLLIN, 0}});
      for (const auto& c : waiting)
        fds.push_back({c->fd, static_cast<short>(c->want_write ? POLLOUT : POLLIN), 0});
      const int ready = poll(fds.data(), fds.size(), 100);
      if (stopping) break;
      if (ready < 0 && errno != EINTR) break;
      if (ready > 0 && (fds[1].revents & POLLIN)) {
        char drain[64];
        while (::read(wake[0], drain, sizeof(drain)) > 0) {
        }
      }
      // Existing connections first (their pollfd indexes are fds[2 + i]), then new ones.
      std::vector<std::unique_ptr<Connection>> still;
      const absl::Time now = absl::Now();
      for (size_t i = 0; i < waiting.size(); ++i) {
        std::unique_ptr<Connection>& c = waiting[i];
        if (ready > 0 && fds[2 + i].revents != 0) {
          if (!Progress(c)) continue;
        }
        if (now >= c->deadline) {
          if (c->awaiting_body) {
            Refuse(std::move(c),
                   absl::DeadlineExceededError(absl::StrCat("request body: not complete within ",
                                                            options.read_timeout_s, " s of its head")),
                   408);
          } else if (c->handshaken && !c->buf.empty()) {
            Refuse(std::move(c),
                   absl::DeadlineExceededError(
                       absl::StrCat("request head: not complete within ", options.header_timeout_s, " s")),
                   408);
          } else {
            Drop(std::move(c));  // idle, or a TLS handshake that did not finish
          }
          continue;
        }
        still.push_back(std::move(c));
      }
      waiting.swap(still);
      if (ready > 0 && (fds[0].revents & POLLIN)) Accept(&waiting);
    }
    for (auto& c : waiting) Drop(std::move(c));
  }

  void Accept(std::vector<std::unique_ptr<Connection>>* waiting) {
    for (;;) {
      sockaddr_storage peer{};
      socklen_t len = sizeof(peer);
      const int fd =
          accept4(listen_fd, reinterpret_cast<sockaddr*>(&peer), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) return;  // EAGAIN: none left (or a transient error: the next poll retries)
      if (open >= options.max_connections) {
        close(fd);
        continue;
      }
      auto c = std::make_unique<Connection>();
      ++open;
      c->fd = fd;
      c->peer_ip = Address(peer, &c->peer_port);
      sockaddr_storage local{};
      len = sizeof(local);
      if (getsockname(fd, reinterpret_cast<sockaddr*>(&local), &len) == 0)
        c->local_ip = Address(local, &c->local_port);
      const int yes = 1;
      setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof(yes));
      if (ssl_ctx != nullptr) {
        c->ssl = SSL_new(ssl_ctx);
        if (c->ssl == nullptr || SSL_set_fd(c->ssl, fd) != 1) {
          Drop(std::move(c));
          continue;
        }
        SSL_set_accept_state(c->ssl);
      } else {
        c->handshaken = true;
      }
      // A new connection has header_timeout_s for its handshake and first head.
      c->started = true;
      c->deadline = absl::Now() + absl::Seconds(options.header_timeout_s);
      if (Progress(c)) waiting->push_back(std::move(c));
    }
  }

  // On a worker: the request whose head is in c->buf, and any pipelined after it.
  void Serve(std::unique_ptr<Connection> c) {
    ConnectionStream stream(*c, absl::Seconds(options.read_timeout_s));
    for (;;) {
      stream.set_read_deadline(absl::Now() + absl::Seconds(options.read_timeout_s));
      ++c->requests;
      const bool close_after =
          !options.keep_alive || c->requests >= options.max_requests_per_connection || stopping;
      bool client_closes = false;
      const bool ok = routes.process_request(stream, close_after, client_closes, nullptr);
      stream.Compact();
      if (!ok || close_after || client_closes) break;
      // TLS may hold decrypted bytes the socket will not signal: take them now.
      if (c->ssl != nullptr && SSL_pending(c->ssl) > 0 && ReadAvailable(*c) < 0) break;
      // A pipelined next request is served here only when its head and body are all read already;
      // otherwise the poll thread waits for the rest (or refuses a bad head).
      const size_t head = RequestHeadLength(c->buf);
      if (head > 0) {
        const std::string_view head_text = std::string_view(c->buf).substr(0, head);
        if (absl::Status st = CheckRequestHead(head_text, options.max_body_bytes); !st.ok()) {
          Refuse(std::move(c), st, HeadRefusalHttp(st));
          return;
        }
        if (BufferedBodyLength(head_text, std::string_view(c->buf).substr(head)).has_value()) continue;
      }
      absl::MutexLock lock(&mu);
      if (stopping) break;
      returned.push_back(std::move(c));
      Wake();
      return;
    }
    Drop(std::move(c));
  }
};

absl::StatusOr<std::unique_ptr<HttpListener>> HttpListener::Start(const HttpListenerOptions& options,
                                                                  const RouteInstaller& install) {
  static std::once_flag sigpipe;
  std::call_once(sigpipe,
                 [] { signal(SIGPIPE, SIG_IGN); });  // a peer gone mid-write is an error, not a signal
  std::string host;
  int port = 0;
  if (absl::Status st = ParseHostPort(options.listen, options.flag, &host, &port); !st.ok()) return st;
  auto listener = std::unique_ptr<HttpListener>(new HttpListener());
  listener->impl_ = std::make_unique<Impl>();
  Impl& impl = *listener->impl_;
  impl.options = options;
  if (!options.tls.cert_file.empty()) {
    impl.ssl_ctx = SSL_CTX_new(TLS_server_method());
    std::string error;
    if (impl.ssl_ctx == nullptr || !ConfigureServerTls(options.tls, *impl.ssl_ctx, &error)) {
      return absl::InvalidArgumentError(error.empty() ? "tls: cannot create the TLS context" : error);
    }
  }
  impl.routes.set_payload_max_length(options.max_body_bytes);
  install(impl.routes);

  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  const std::string service = std::to_string(port);
  if (getaddrinfo(host.c_str(), service.c_str(), &hints, &found) != 0 || found == nullptr) {
    return absl::UnavailableError(absl::StrCat(options.flag, ": cannot resolve ", options.listen));
  }
  for (addrinfo* a = found; a != nullptr && impl.listen_fd < 0; a = a->ai_next) {
    const int fd = socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    // SO_REUSEADDR only (quick restarts past TIME_WAIT): SO_REUSEPORT would let a second process bind
    // the same port and silently take half of its connections.
    const int yes = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
    if (bind(fd, a->ai_addr, a->ai_addrlen) == 0 && ::listen(fd, SOMAXCONN) == 0) {
      impl.listen_fd = fd;
    } else {
      close(fd);
    }
  }
  freeaddrinfo(found);
  if (impl.listen_fd < 0)
    return absl::UnavailableError(absl::StrCat(options.flag, ": cannot bind ", options.listen));
  sockaddr_storage bound{};
  socklen_t len = sizeof(bound);
  getsockname(impl.listen_fd, reinterpret_cast<sockaddr*>(&bound), &len);
  Address(bound, &listener->port_);
  if (pipe2(impl.wake, O_NONBLOCK | O_CLOEXEC) != 0) {
    return absl::UnavailableError(absl::StrCat(options.flag, ": cannot create the listener's wake-up pipe"));
  }
  impl.workers = std::make_unique<httplib::ThreadPool>(static_cast<size_t>(std::max(1, options.threads)));
  impl.poller = std::thread([&impl] { impl.Poll(); });
  return listener;
}

HttpListener::~HttpListener() { Stop(); }

void HttpListener::Stop() {
  absl::MutexLock lock(&stop_mu_);
  if (stopped_) return;
  stopped_ = true;
  if (!impl_) return;
  impl_->stopping = true;
  impl_->Wake();
  if (impl_->poller.joinable()) impl_->poller.join();
  // No more connections: close the port now, not when the listener is destroyed (the kernel would
  // otherwise keep accepting into the backlog, and clients would wait for answers that never come).
  if (impl_->listen_fd >= 0) {
    close(impl_->listen_fd);
    impl_->listen_fd = -1;
  }
  // Requests being handled answer (their connections then close); queued ones are served too.
  if (impl_->workers) impl_->workers->shutdown();
  absl::MutexLock returned(&impl_->mu);
  impl_->returned.clear();
}

}  // namespace sparseplan::server
