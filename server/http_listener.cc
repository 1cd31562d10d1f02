#include "server/http_listener.h"

#include <openssl/err.h>
#include <openssl/ssl.h>
#include <sys/socket.h>

#include <algorithm>
#include <atomic>
#include <chrono>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "httplib.h"

namespace sparseplan::server {
namespace {

std::string OpenSslError() {
  const unsigned long e = ERR_get_error();
  if (e == 0) return "unknown error";
  char buf[256];
  ERR_error_string_n(e, buf, sizeof(buf));
  return buf;
}

// Mirrors the gRPC listener: the same chain and key, client certificates verified against the CA when
// one is given and required only with require_client_cert. `error` receives the first failure.
bool SetUpTls(const TlsOptions& tls, SSL_CTX& ctx, std::string* error) {
  SSL_CTX_set_min_proto_version(&ctx, TLS1_2_VERSION);
  SSL_CTX_set_options(&ctx, SSL_OP_NO_COMPRESSION | SSL_OP_NO_SESSION_RESUMPTION_ON_RENEGOTIATION);
  if (SSL_CTX_use_certificate_chain_file(&ctx, tls.cert_file.c_str()) != 1) {
    *error = absl::StrCat("tls-cert: cannot use '", tls.cert_file, "': ", OpenSslError());
    return false;
  }
  if (SSL_CTX_use_PrivateKey_file(&ctx, tls.key_file.c_str(), SSL_FILETYPE_PEM) != 1 ||
      SSL_CTX_check_private_key(&ctx) != 1) {
    *error = absl::StrCat("tls-key: cannot use '", tls.key_file, "' with the certificate: ", OpenSslError());
    return false;
  }
  if (!tls.client_ca_file.empty()) {
    STACK_OF(X509_NAME)* names = SSL_load_client_CA_file(tls.client_ca_file.c_str());
    if (names == nullptr || SSL_CTX_load_verify_locations(&ctx, tls.client_ca_file.c_str(), nullptr) != 1) {
      if (names != nullptr) sk_X509_NAME_pop_free(names, X509_NAME_free);
      *error = absl::StrCat("tls-client-ca: cannot use '", tls.client_ca_file, "': ", OpenSslError());
      return false;
    }
    SSL_CTX_set_client_CA_list(&ctx, names);  // takes ownership
    SSL_CTX_set_verify(
        &ctx, SSL_VERIFY_PEER | (tls.require_client_cert ? SSL_VERIFY_FAIL_IF_NO_PEER_CERT : 0), nullptr);
  }
  return true;
}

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

absl::StatusOr<std::unique_ptr<HttpListener>> HttpListener::Start(const HttpListenerOptions& options,
                                                                  const RouteInstaller& install) {
  std::string host;
  int port = 0;
  if (absl::Status st = ParseHostPort(options.listen, options.flag, &host, &port); !st.ok()) return st;
  auto listener = std::unique_ptr<HttpListener>(new HttpListener());
  if (options.tls.cert_file.empty()) {
    listener->server_ = std::make_unique<httplib::Server>();
  } else {
    std::string error;
    auto ssl = std::make_unique<httplib::SSLServer>(
        [&](SSL_CTX& ctx) { return SetUpTls(options.tls, ctx, &error); });
    if (!ssl->is_valid()) {
      return absl::InvalidArgumentError(error.empty() ? "tls: cannot create the TLS context" : error);
    }
    listener->server_ = std::move(ssl);
  }
  httplib::Server& server = *listener->server_;
  const size_t threads = static_cast<size_t>(std::max(1, options.threads));
  server.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  server.set_payload_max_length(options.max_body_bytes);
  if (!options.keep_alive) server.set_keep_alive_max_count(1);
  // httplib's default also sets SO_REUSEPORT, which lets a second process bind the same port and
  // silently take half of its connections. Only SO_REUSEADDR (quick restarts past TIME_WAIT).
  server.set_socket_options([](socket_t sock) {
    const int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
  });
  install(server);

  listener->port_ = port == 0 ? server.bind_to_any_port(host) : (server.bind_to_port(host, port) ? port : -1);
  if (listener->port_ <= 0) {
    return absl::UnavailableError(absl::StrCat(options.flag, ": cannot bind ", options.listen));
  }
  auto exited = std::make_shared<std::atomic<bool>>(false);
  listener->thread_ = std::thread([&server, exited] {
    server.listen_after_bind();
    *exited = true;
  });
  // cpp-httplib 0.11 has no wait_until_ready(): poll until the accept loop runs.
  while (!server.is_running() && !*exited) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (!server.is_running()) {
    listener->thread_.join();
    return absl::UnavailableError(absl::StrCat(options.flag, ": cannot serve on ", options.listen));
  }
  return listener;
}

HttpListener::~HttpListener() { Stop(); }

void HttpListener::Stop() {
  absl::MutexLock lock(&stop_mu_);
  if (stopped_) return;
  stopped_ = true;
  if (server_) server_->stop();
  // listen_after_bind returns only after its worker pool has joined, i.e. after running handlers.
  if (thread_.joinable()) thread_.join();
}

}  // namespace sparseplan::server
