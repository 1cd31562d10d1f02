// TestCertificates: a throwaway PKI for TLS tests, made with the openssl CLI in a temporary folder: a CA,
// a second CA that nothing trusts, a server certificate for 127.0.0.1/localhost, a client certificate and
// a client certificate of the other CA; more server certificates of the same CA on request (rotation).
#ifndef SPARSEPLAN_TESTS_SUPPORT_TEST_CERTIFICATES_H_
#define SPARSEPLAN_TESTS_SUPPORT_TEST_CERTIFICATES_H_

#include <string>

#include "absl/status/status.h"
#include "tests/support/temp_dir.h"

namespace sparseplan::testing {

// Not thread-safe. Files: ca.{pem,key}, other-ca.{pem,key}, server.{pem,key} (CN "server"),
// client.{pem,key} (CN "client"), stranger.{pem,key} (CN "stranger", signed by other-ca); EC P-256 keys,
// valid for 2 days.
class TestCertificates {
 public:
  // Makes every file above. Internal error quoting the failed command and openssl's output otherwise.
  absl::Status Make();
  // Another server certificate <name>.{pem,key} for 127.0.0.1/localhost with CN `name`, signed by ca.
  absl::Status AddServer(const std::string& name);

  std::string File(const std::string& name) const { return dir_.File(name); }
  // The contents of File(name).
  std::string Pem(const std::string& name) const;

 private:
  absl::Status Run(const std::string& command) const;
  absl::Status Leaf(const std::string& name, const std::string& issuer, const std::string& extensions) const;

  TempDir dir_;
};

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_SUPPORT_TEST_CERTIFICATES_H_
