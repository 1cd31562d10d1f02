#include "tests/support/test_certificates.h"

#include <cstdlib>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"

namespace sparseplan::testing {
namespace {

constexpr char kKey[] = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
constexpr char kServerExtensions[] =
    "subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\nextendedKeyUsage=serverAuth\n";
constexpr char kClientExtensions[] = "basicConstraints=CA:FALSE\nextendedKeyUsage=clientAuth\n";

}  // namespace

absl::Status TestCertificates::Run(const std::string& command) const {
  const std::string log = dir_.File("openssl.log");
  if (std::system(absl::StrCat("(", command, ") > '", log, "' 2>&1").c_str()) == 0) return absl::OkStatus();
  std::ifstream in(log);
  std::stringstream output;
  output << in.rdbuf();
  return absl::InternalError(absl::StrCat("openssl failed: ", command, "\n", output.str()));
}

absl::Status TestCertificates::Leaf(const std::string& name, const std::string& issuer,
                                    const std::string& extensions) const {
  const std::string d = dir_.path() + "/";
  std::ofstream(d + name + ".ext") << extensions;
  return Run(absl::StrCat("openssl req ", kKey, " -keyout ", d, name, ".key -out ", d, name,
                          ".csr -subj '/CN=", name, "' && openssl x509 -req -in ", d, name, ".csr -CA ", d,
                          issuer, ".pem -CAkey ", d, issuer, ".key -CAcreateserial -days 2 -out ", d, name,
                          ".pem -extfile ", d, name, ".ext"));
}

absl::Status TestCertificates::Make() {
  const std::string d = dir_.path() + "/";
  for (const std::string ca : {"ca", "other-ca"}) {
    if (absl::Status s = Run(absl::StrCat("openssl req -x509 ", kKey, " -keyout ", d, ca, ".key -out ", d, ca,
                                          ".pem -days 2 -subj '/CN=sparseplan test ", ca,
                                          "' -addext basicConstraints=critical,CA:TRUE",
                                          " -addext keyUsage=critical,keyCertSign,cRLSign"));
        !s.ok()) {
      return s;
    }
  }
  if (absl::Status s = Leaf("server", "ca", kServerExtensions); !s.ok()) return s;
  if (absl::Status s = Leaf("client", "ca", kClientExtensions); !s.ok()) return s;
  return Leaf("stranger", "other-ca", kClientExtensions);
}

absl::Status TestCertificates::AddServer(const std::string& name) {
  return Leaf(name, "ca", kServerExtensions);
}

std::string TestCertificates::Pem(const std::string& name) const {
  std::ifstream in(dir_.File(name), std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace sparseplan::testing
