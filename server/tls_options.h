// TLS settings shared by every listener of the server (gRPC, the JSON gateway).
#ifndef SPARSEPLAN_SERVER_TLS_OPTIONS_H_
#define SPARSEPLAN_SERVER_TLS_OPTIONS_H_

#include <string>

namespace sparseplan::server {

struct TlsOptions {
  std::string cert_file;       // PEM server certificate chain; empty: no TLS
  std::string key_file;        // PEM private key
  std::string client_ca_file;  // PEM CA that client certificates must chain to (mutual TLS)
  bool require_client_cert = false;
  // How often the certificate and key files are checked for changes (seconds, >= 1): a rotated pair
  // (both files replaced; a key that does not match its certificate is ignored until it does) serves
  // new connections from then on, on every listener, without a restart.
  int reload_interval_s = 10;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_TLS_OPTIONS_H_
