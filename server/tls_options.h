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
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_TLS_OPTIONS_H_
