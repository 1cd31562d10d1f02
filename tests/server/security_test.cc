// Transport security and authorization of the real server: TLS (certificates made at test time with the
// openssl CLI), mutual TLS, planning and admin API keys, and the refusal to serve plaintext on a
// non-loopback address.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>

#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"
#include "tests/support/test_certificates.h"

namespace sparseplan::testing {
namespace {

using Certificates = TestCertificates;

std::shared_ptr<grpc::Channel> TlsChannel(const std::string& address, const Certificates& certs,
                                          const std::string& client = "") {
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = certs.Pem("ca.pem");
  if (!client.empty()) {
    ssl.pem_private_key = certs.Pem(client + ".key");
    ssl.pem_cert_chain = certs.Pem(client + ".pem");
  }
  return grpc::CreateChannel(address, grpc::SslCredentials(ssl));
}

grpc::Status Rank(const std::shared_ptr<grpc::Channel>& channel, const std::string& api_key = "",
                  const std::string& authorization = "") {
  auto stub = v1::Planner::NewStub(channel);
  grpc::ClientContext context;
  SetTimeout(context, 20000);
  if (!api_key.empty()) context.AddMetadata("x-api-key", api_key);
  if (!authorization.empty()) context.AddMetadata("authorization", authorization);
  v1::RankResponse response;
  return stub->Rank(&context, MakeRankRequest(2, 1), &response);
}

class SecurityTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    certs_ = new Certificates();
    const absl::Status made = certs_->Make();
    ASSERT_TRUE(made.ok()) << made;
  }
  static void TearDownTestSuite() {
    delete certs_;
    certs_ = nullptr;
  }
  static Certificates* certs_;
};
Certificates* SecurityTest::certs_ = nullptr;

TEST_F(SecurityTest, TlsServesAndRefusesPlaintextClients) {
  auto server = ServerProcess::Start({.args = {"--threads", "2", "--tls-cert", certs_->File("server.pem"),
                                               "--tls-key", certs_->File("server.key")}});
  ASSERT_TRUE(server.ok()) << server.status();
  const std::string address = (*server)->address();
  auto tls = TlsChannel(address, *certs_);
  const grpc::Status ok = Rank(tls);
  EXPECT_TRUE(ok.ok()) << ok.error_code() << ": " << ok.error_message();
  EXPECT_EQ(HealthCheck(tls), "SERVING");
  // By name as well as by address: the certificate carries both.
  EXPECT_EQ(HealthCheck(TlsChannel("localhost:" + std::to_string((*server)->grpc_port()), *certs_)),
            "SERVING");

  auto plaintext = Connect(address);
  auto stub = v1::Planner::NewStub(plaintext);
  grpc::ClientContext context;
  SetTimeout(context, 3000);
  v1::RankResponse response;
  const grpc::Status refused = stub->Rank(&context, MakeRankRequest(2, 1), &response);
  EXPECT_FALSE(refused.ok());
  EXPECT_TRUE(refused.error_code() == grpc::StatusCode::UNAVAILABLE ||
              refused.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED)
      << refused.error_code();
  // Idle connections make the server's drain wait for gRPC's GOAWAY handshake; close them first.
  stub.reset();
  plaintext.reset();
  tls.reset();
  EXPECT_EQ((*server)->Stop(), 0);
}

TEST_F(SecurityTest, MutualTlsRequiresAClientCertificateFromTheCa) {
  auto server = ServerProcess::Start({.args = {"--threads", "2", "--tls-cert", certs_->File("server.pem"),
                                               "--tls-key", certs_->File("server.key"), "--tls-client-ca",
                                               certs_->File("ca.pem"), "--tls-require-client-cert"}});
  ASSERT_TRUE(server.ok()) << server.status();
  const std::string address = (*server)->address();
  const grpc::Status with_cert = Rank(TlsChannel(address, *certs_, "client"));
  EXPECT_TRUE(with_cert.ok()) << with_cert.error_code() << ": " << with_cert.error_message();
  for (const std::string client : {"", "stranger"}) {
    const grpc::Status refused = Rank(TlsChannel(address, *certs_, client));
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::UNAVAILABLE)
        << "client '" << client << "': " << refused.error_message();
  }
  EXPECT_EQ((*server)->Stop(), 0);
}

grpc::Status Load(const std::shared_ptr<grpc::Channel>& channel, const std::string& key) {
  auto stub = v1::Models::NewStub(channel);
  grpc::ClientContext context;
  SetTimeout(context, 30000);
  if (!key.empty()) context.AddMetadata("x-api-key", key);
  v1::LoadModelRequest request;
  request.set_name("arm");
  v1::ModelDescription response;
  return stub->Load(&context, request, &response);
}

grpc::Status Unload(const std::shared_ptr<grpc::Channel>& channel, const std::string& key,
                    const std::string& name = "arm") {
  auto stub = v1::Models::NewStub(channel);
  grpc::ClientContext context;
  SetTimeout(context, 5000);
  if (!key.empty()) context.AddMetadata("x-api-key", key);
  v1::UnloadModelRequest request;
  request.mutable_model()->set_name(name);
  v1::UnloadModelResponse response;
  return stub->Unload(&context, request, &response);
}

grpc::Status List(const std::shared_ptr<grpc::Channel>& channel, const std::string& key) {
  auto stub = v1::Models::NewStub(channel);
  grpc::ClientContext context;
  SetTimeout(context, 5000);
  if (!key.empty()) context.AddMetadata("x-api-key", key);
  v1::ListModelsResponse response;
  return stub->List(&context, {}, &response);
}

TEST_F(SecurityTest, ApiKeysSeparatePlanningFromAdministration) {
  TempDir repo;
  ASSERT_TRUE(
      io::WriteModelBundle(*io::MakeRandomModelBundle(io::SmallConfig(), 5), repo.File("arm/1")).ok());
  auto server = ServerProcess::Start({.args = {"--threads", "2", "--model-repository", repo.path(),
                                               "--api-key", "plan-key", "--admin-key", "admin-key"}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto channel = Connect((*server)->address());

  const grpc::Status none = Rank(channel);
  EXPECT_EQ(none.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_NE(none.error_message().find("x-api-key"), std::string::npos) << none.error_message();
  EXPECT_EQ(Rank(channel, "wrong-key").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(Rank(channel, "plan-key").ok());
  EXPECT_TRUE(Rank(channel, "", "Bearer plan-key").ok());
  EXPECT_TRUE(Rank(channel, "admin-key").ok());  // an admin may plan
  EXPECT_EQ(Rank(channel, "", "Bearer wrong").error_code(), grpc::StatusCode::UNAUTHENTICATED);

  // Streams check the key before the first message.
  {
    auto stub = v1::Planner::NewStub(channel);
    grpc::ClientContext context;
    SetTimeout(context, 5000);
    auto stream = stub->Stream(&context);
    v1::StreamRequest open;
    *open.mutable_open() = MakeOpenSession("no-key");
    stream->Write(open);
    stream->WritesDone();
    v1::StreamResponse response;
    EXPECT_FALSE(stream->Read(&response));
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }

  EXPECT_EQ(List(channel, "").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(List(channel, "plan-key").ok());
  const grpc::Status denied = Load(channel, "plan-key");
  EXPECT_EQ(denied.error_code(), grpc::StatusCode::PERMISSION_DENIED) << denied.error_message();
  EXPECT_EQ(Unload(channel, "plan-key").error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(Load(channel, "").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Load(channel, "wrong-key").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  const grpc::Status loaded = Load(channel, "admin-key");
  EXPECT_TRUE(loaded.ok()) << loaded.error_message();
  EXPECT_TRUE(Unload(channel, "admin-key").ok());
  // Health stays open to probes without keys.
  EXPECT_EQ(HealthCheck(channel), "SERVING");
  channel.reset();
  EXPECT_EQ((*server)->Stop(), 0);
}

TEST_F(SecurityTest, PlanningKeysAloneAlsoGuardAdministration) {
  // Without --admin-key, model administration needs at least a planning key: configuring keys must
  // never leave Load/Unload open to anonymous callers.
  auto server = ServerProcess::Start({.args = {"--threads", "2", "--api-key", "plan-key"}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto channel = Connect((*server)->address());
  EXPECT_EQ(Unload(channel, "", "default").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Unload(channel, "wrong", "default").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(Rank(channel, "plan-key").ok());  // the default model is still there
  channel.reset();
  EXPECT_EQ((*server)->Stop(), 0);
}

TEST_F(SecurityTest, AdminKeyAloneLeavesPlanningOpen) {
  // --api-key absent: "planning is open" (the flag's help), even when an admin key is configured.
  auto server = ServerProcess::Start({.args = {"--threads", "2", "--admin-key", "admin-key"}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto channel = Connect((*server)->address());
  const grpc::Status open = Rank(channel);
  EXPECT_TRUE(open.ok()) << open.error_code() << ": " << open.error_message();
  EXPECT_EQ(Unload(channel, "", "default").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  channel.reset();
  EXPECT_EQ((*server)->Stop(), 0);
}

TEST_F(SecurityTest, RefusesPlaintextOnANonLoopbackAddress) {
  std::string err;
  auto code = RunServerToExit({"--no-calibrate", "--listen", "0.0.0.0:0"}, &err, std::chrono::seconds(30));
  ASSERT_TRUE(code.ok()) << code.status();
  EXPECT_EQ(*code, 2) << err;
  EXPECT_NE(err.find("refusing plaintext on non-loopback address 0.0.0.0:0"), std::string::npos) << err;
  EXPECT_NE(err.find("--allow-insecure-remote"), std::string::npos) << err;

  code = RunServerToExit({"--no-calibrate", "--tls-cert", certs_->File("server.pem"), "--tls-key",
                          certs_->File("server.key"), "--tls-require-client-cert"},
                         &err, std::chrono::seconds(30));
  ASSERT_TRUE(code.ok()) << code.status();
  EXPECT_EQ(*code, 2) << err;
  EXPECT_NE(err.find("--tls-client-ca"), std::string::npos) << err;

  // Explicitly allowed, it serves (on every address, so also on loopback).
  auto server =
      ServerProcess::Start({.args = {"--threads", "2", "--allow-insecure-remote"}, .listen = "0.0.0.0:0"});
  ASSERT_TRUE(server.ok()) << server.status();
  EXPECT_EQ(HealthCheck(Connect((*server)->address())), "SERVING");
  EXPECT_EQ((*server)->Stop(), 0);
}

}  // namespace
}  // namespace sparseplan::testing
