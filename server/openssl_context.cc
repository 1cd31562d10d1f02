#include "server/openssl_context.h"

#include <openssl/err.h>
#include <openssl/pem.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstdio>
#include <memory>

#include "absl/base/thread_annotations.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"

namespace sparseplan::server {
namespace {

// A file's identity for change detection: modification time and size.
struct FileStamp {
  int64_t mtime_ns = -1, size = -1;
  bool operator==(const FileStamp&) const = default;
};

FileStamp StampOf(const std::string& path) {
  struct stat st;
  if (stat(path.c_str(), &st) != 0) return {};
  return {static_cast<int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec,
          static_cast<int64_t>(st.st_size)};
}

struct X509Free {
  void operator()(X509* x) const { X509_free(x); }
};
struct KeyFree {
  void operator()(EVP_PKEY* k) const { EVP_PKEY_free(k); }
};
struct ChainFree {
  void operator()(STACK_OF(X509) * c) const { sk_X509_pop_free(c, X509_free); }
};

// One certificate chain and its key, read from PEM files.
struct Identity {
  std::unique_ptr<X509, X509Free> leaf;
  std::unique_ptr<STACK_OF(X509), ChainFree> chain;  // the certificates after the leaf
  std::unique_ptr<EVP_PKEY, KeyFree> key;
};

// Reads both files; nullptr unless the chain has a leaf and the key matches it.
std::shared_ptr<const Identity> LoadIdentity(const std::string& cert_file, const std::string& key_file) {
  auto identity = std::make_shared<Identity>();
  std::unique_ptr<BIO, decltype(&BIO_free)> certs(BIO_new_file(cert_file.c_str(), "r"), BIO_free);
  std::unique_ptr<BIO, decltype(&BIO_free)> key(BIO_new_file(key_file.c_str(), "r"), BIO_free);
  if (!certs || !key) return nullptr;
  identity->leaf.reset(PEM_read_bio_X509(certs.get(), nullptr, nullptr, nullptr));
  identity->chain.reset(sk_X509_new_null());
  while (X509* next = PEM_read_bio_X509(certs.get(), nullptr, nullptr, nullptr)) {
    sk_X509_push(identity->chain.get(), next);
  }
  identity->key.reset(PEM_read_bio_PrivateKey(key.get(), nullptr, nullptr, nullptr));
  ERR_clear_error();  // the end of the chain reads as an error
  if (!identity->leaf || !identity->key ||
      X509_check_private_key(identity->leaf.get(), identity->key.get()) != 1) {
    ERR_clear_error();
    return nullptr;
  }
  return identity;
}

// The reloading state of one SSL_CTX (in its ex_data; freed with it). Thread-safe: handshakes on every
// listener thread read it.
class ReloadingIdentity {
 public:
  ReloadingIdentity(const TlsOptions& tls, std::shared_ptr<const Identity> first)
      : cert_file_(tls.cert_file),
        key_file_(tls.key_file),
        interval_(absl::Seconds(std::max(1, tls.reload_interval_s))),
        stamps_{StampOf(tls.cert_file), StampOf(tls.key_file)},
        current_(std::move(first)),
        next_check_(absl::Now() + interval_) {}

  // The identity to present now, after a reload when one is due and the files changed. Loads files
  // under the lock at most once per interval (a handshake already waits on I/O).
  std::shared_ptr<const Identity> Current() {
    absl::MutexLock lock(&mu_);
    const absl::Time now = absl::Now();
    if (now < next_check_) return current_;
    next_check_ = now + interval_;
    const Stamps stamps{StampOf(cert_file_), StampOf(key_file_)};
    if (stamps == stamps_) return current_;
    // A pair half-written (a new certificate beside the old key) does not load; keep serving the old
    // one and look again next interval, since the stamps are only taken once a pair loads.
    if (auto next = LoadIdentity(cert_file_, key_file_)) {
      current_ = std::move(next);
      stamps_ = stamps;
    }
    return current_;
  }

 private:
  struct Stamps {
    FileStamp cert, key;
    bool operator==(const Stamps&) const = default;
  };
  const std::string cert_file_, key_file_;
  const absl::Duration interval_;
  absl::Mutex mu_;
  Stamps stamps_ ABSL_GUARDED_BY(mu_);
  std::shared_ptr<const Identity> current_ ABSL_GUARDED_BY(mu_);
  absl::Time next_check_ ABSL_GUARDED_BY(mu_);
};

void FreeReloadingIdentity(void*, void* ptr, CRYPTO_EX_DATA*, int, long, void*) {
  delete static_cast<ReloadingIdentity*>(ptr);
}

// The ex_data slot of every context's ReloadingIdentity, allocated once.
int ReloadingIdentityIndex() {
  static const int index = SSL_CTX_get_ex_new_index(0, nullptr, nullptr, nullptr, FreeReloadingIdentity);
  return index;
}

// OpenSSL's certificate callback: sets this connection's chain and key from the context's current
// identity. 1 to go on, 0 to fail the handshake.
int UseCurrentIdentity(SSL* ssl, void* arg) {
  std::shared_ptr<const Identity> identity = static_cast<ReloadingIdentity*>(arg)->Current();
  if (SSL_use_certificate(ssl, identity->leaf.get()) != 1 ||
      SSL_use_PrivateKey(ssl, identity->key.get()) != 1 || SSL_set1_chain(ssl, identity->chain.get()) != 1) {
    return 0;
  }
  return 1;
}

}  // namespace

std::string OpenSslError() {
  const unsigned long e = ERR_get_error();
  if (e == 0) return "unknown error";
  char buf[256];
  ERR_error_string_n(e, buf, sizeof(buf));
  return buf;
}

bool ConfigureServerTls(const TlsOptions& tls, SSL_CTX& ctx, std::string* error) {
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
  std::shared_ptr<const Identity> first = LoadIdentity(tls.cert_file, tls.key_file);
  if (first == nullptr) {
    *error =
        absl::StrCat("tls-cert: cannot read the chain of '", tls.cert_file, "' with '", tls.key_file, "'");
    return false;
  }
  auto* reloading = new ReloadingIdentity(tls, std::move(first));
  if (SSL_CTX_set_ex_data(&ctx, ReloadingIdentityIndex(), reloading) != 1) {
    delete reloading;
    *error = absl::StrCat("tls-cert: ", OpenSslError());
    return false;
  }
  SSL_CTX_set_cert_cb(&ctx, UseCurrentIdentity, reloading);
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

}  // namespace sparseplan::server
