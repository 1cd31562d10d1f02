// Certificate rotation under a running server: the certificate and key files are replaced (as a
// Kubernetes Secret update or cert-manager renewal does) and new connections on the gRPC port and on the
// JSON gateway present the new certificate within the reload interval, while a connection made before
// the rotation keeps working. No restart.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "absl/strings/str_cat.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "tests/support/server_process.h"
#include "tests/support/test_certificates.h"
#include "tests/support/wait_until.h"

namespace sparseplan::testing {
namespace {

// Copies `from` over `to` atomically (a new file renamed into place, as a Secret update swaps links).
void Replace(const std::string& from, const std::string& to) {
  std::filesystem::copy_file(from, to + ".new", std::filesystem::copy_options::overwrite_existing);
  std::filesystem::rename(to + ".new", to);
}

// A channel of its own (its own connection, never a shared subchannel) trusting the test CA.
std::shared_ptr<grpc::Channel> FreshChannel(const ServerProcess& server, const TestCertificates& certs) {
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = certs.Pem("ca.pem");
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  return grpc::CreateCustomChannel(server.address(), grpc::SslCredentials(ssl), args);
}

// The common name of the certificate the gRPC port presented to a health check over `channel`; "" when
// the call failed.
std::string GrpcPeerName(const std::shared_ptr<grpc::Channel>& channel) {
  auto stub = grpc::health::v1::Health::NewStub(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  grpc::health::v1::HealthCheckRequest request;
  grpc::health::v1::HealthCheckResponse response;
  if (!stub->Check(&context, request, &response).ok()) return "";
  const auto names = context.auth_context()->FindPropertyValues("x509_common_name");
  return names.empty() ? "" : std::string(names.front().data(), names.front().size());
}

// The subject of the certificate the gateway presents to a new TLS connection (openssl s_client).
std::string GatewaySubject(const ServerProcess& server, const TestCertificates& certs) {
  const std::string command = absl::StrCat(
      "openssl s_client -connect 127.0.0.1:", server.http_port(), " -CAfile ", certs.File("ca.pem"),
      " -verify_return_error </dev/null 2>/dev/null | openssl x509 -noout -subject 2>/dev/null");
  std::string out;
  if (FILE* pipe = popen(command.c_str(), "r")) {
    char buf[256];
    while (fgets(buf, sizeof(buf), pipe) != nullptr) out += buf;
    pclose(pipe);
  }
  return out;
}

// Each check makes a new TLS connection: poll every 200 ms.
bool WaitFor(std::chrono::seconds timeout, const std::function<bool()>& done) {
  return WaitUntil(timeout, done, std::chrono::milliseconds(200));
}

TEST(TlsRotationTest, NewConnectionsGetTheRotatedCertificateWithoutARestart) {
  TestCertificates certs;
  absl::Status made = certs.Make();
  ASSERT_TRUE(made.ok()) << made;
  made = certs.AddServer("rotated");
  ASSERT_TRUE(made.ok()) << made;
  TempDir live;  // the files the server watches
  const std::string cert = live.File("tls.crt"), key = live.File("tls.key");
  Replace(certs.File("server.pem"), cert);
  Replace(certs.File("server.key"), key);
  auto server = ServerProcess::Start(
      {.args = {"--quiet", "--tls-cert", cert, "--tls-key", key, "--tls-reload-interval-s", "1"},
       .http = true});
  ASSERT_TRUE(server.ok()) << server.status();
  const ServerProcess& s = **server;

  auto before = FreshChannel(s, certs);
  ASSERT_EQ(GrpcPeerName(before), "server");
  ASSERT_NE(GatewaySubject(s, certs).find("CN = server"), std::string::npos) << GatewaySubject(s, certs);

  // Key first, then certificate: for a moment the pair does not match, and the old one stays in use.
  Replace(certs.File("rotated.key"), key);
  Replace(certs.File("rotated.pem"), cert);
  EXPECT_TRUE(
      WaitFor(std::chrono::seconds(20), [&] { return GrpcPeerName(FreshChannel(s, certs)) == "rotated"; }))
      << "the gRPC port still presents: " << GrpcPeerName(FreshChannel(s, certs));
  EXPECT_TRUE(WaitFor(std::chrono::seconds(20),
                      [&] { return GatewaySubject(s, certs).find("CN = rotated") != std::string::npos; }))
      << "the gateway still presents: " << GatewaySubject(s, certs);
  // The connection made before the rotation still serves calls (with the certificate it was made with).
  EXPECT_EQ(GrpcPeerName(before), "server");
  // A file that is no certificate at all: the gateway keeps its last good pair; gRPC's provider fails new
  // handshakes until the files hold a good pair again (OPERATIONS.md, "TLS and keys"), and then serves it.
  {
    FILE* f = std::fopen((cert + ".new").c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("not a certificate\n", f);
    std::fclose(f);
    std::filesystem::rename(cert + ".new", cert);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  EXPECT_NE(GatewaySubject(s, certs).find("CN = rotated"), std::string::npos) << GatewaySubject(s, certs);
  EXPECT_EQ(GrpcPeerName(before), "server");  // open connections are not affected
  Replace(certs.File("rotated.pem"), cert);
  EXPECT_TRUE(
      WaitFor(std::chrono::seconds(20), [&] { return GrpcPeerName(FreshChannel(s, certs)) == "rotated"; }));
}

}  // namespace
}  // namespace sparseplan::testing
