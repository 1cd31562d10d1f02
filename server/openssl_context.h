// OpenSSL server contexts for the HTTP listeners (the JSON gateway, /metrics): the TLS settings the
// gRPC listener gets from gRPC's SSL credentials, applied to an SSL_CTX.
#ifndef SPARSEPLAN_SERVER_OPENSSL_CONTEXT_H_
#define SPARSEPLAN_SERVER_OPENSSL_CONTEXT_H_

#include <openssl/ssl.h>

#include <string>

#include "server/tls_options.h"

namespace sparseplan::server {

// Configures `ctx` as the gRPC listener is: TLS 1.2 or later, the same certificate chain and key, client
// certificates verified against tls.client_ca_file when one is given and required only with
// require_client_cert. The chain and key are reloaded as the gRPC listener's are: every handshake that
// starts tls.reload_interval_s or more after the last check looks at both files, and a changed pair that
// loads and matches serves that and every later connection (the context owns the reloading state).
// False with *error naming the flag and OpenSSL's reason at the first failure.
bool ConfigureServerTls(const TlsOptions& tls, SSL_CTX& ctx, std::string* error);

// The oldest error on this thread's OpenSSL error queue as text (and takes it off), "unknown error" when
// none.
std::string OpenSslError();

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_OPENSSL_CONTEXT_H_
