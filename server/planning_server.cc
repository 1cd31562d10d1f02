#include "server/planning_server.h"

#include <cstdio>
#include <fstream>
#include <sstream>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>

#include "absl/strings/str_cat.h"
#include "nlohmann/json.hpp"

namespace sparseplan::server {
namespace {

absl::StatusOr<std::string> ReadFile(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::InvalidArgumentError(absl::StrCat(what, ": cannot read '", path, "'"));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

bool IsLoopbackAddress(const std::string& host_port) {
  std::string host = host_port;
  const size_t colon = host.rfind(':');
  if (!host.empty() && host.front() == '[') {
    host = host.substr(1, host.find(']') - 1);
  } else if (colon != std::string::npos && host.find(':') == colon) {
    host = host.substr(0, colon);
  }
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

absl::StatusOr<std::unique_ptr<PlanningServer>> PlanningServer::Start(const ServerOptions& options) {
  const bool tls = !options.tls.cert_file.empty();
  if (!tls && !IsLoopbackAddress(options.listen) && !options.allow_insecure_remote) {
    return absl::InvalidArgumentError(absl::StrCat(
        "listen: refusing plaintext on non-loopback address ", options.listen,
        "; configure --tls-cert/--tls-key or pass --allow-insecure-remote"));
  }
  if (options.tls.require_client_cert && options.tls.client_ca_file.empty()) {
    return absl::InvalidArgumentError("tls: --tls-require-client-cert needs --tls-client-ca");
  }
  auto s = std::unique_ptr<PlanningServer>(new PlanningServer());
  s->options_ = options;
  s->pool_ = std::make_unique<ComputePool>(options.compute_threads > 0 ? options.compute_threads
                                                                       : ComputePool::DefaultThreads());
  auto models = ModelRepository::Create(options.models, *s->pool_);
  if (!models.ok()) return models.status();
  s->models_ = std::move(*models);
  s->batcher_ = std::make_unique<Batcher>(options.batcher, *s->pool_);
  s->sessions_ = std::make_unique<SessionStore>(options.sessions);
  s->core_ = std::make_unique<PlannerCore>(options.planner, *s->models_, *s->batcher_, *s->sessions_, *s->pool_);
  RpcObserver observer = [raw = s.get()](const RpcRecord& r) { raw->LogRpc(r); };
  s->planner_service_ = std::make_unique<PlannerService>(*s->core_, s->options_.auth, s->draining_, observer);
  s->models_service_ = std::make_unique<ModelsService>(*s->models_, s->options_.auth, observer);

  std::shared_ptr<grpc::ServerCredentials> creds;
  if (tls) {
    auto cert = ReadFile(options.tls.cert_file, "tls-cert");
    if (!cert.ok()) return cert.status();
    auto key = ReadFile(options.tls.key_file, "tls-key");
    if (!key.ok()) return key.status();
    grpc::SslServerCredentialsOptions ssl(options.tls.require_client_cert
                                              ? GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY
                                              : GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
    if (!options.tls.client_ca_file.empty()) {
      auto ca = ReadFile(options.tls.client_ca_file, "tls-client-ca");
      if (!ca.ok()) return ca.status();
      ssl.pem_root_certs = *ca;
      if (!options.tls.require_client_cert) ssl.client_certificate_request = GRPC_SSL_REQUEST_CLIENT_CERTIFICATE_AND_VERIFY;
    }
    ssl.pem_key_cert_pairs.push_back({*key, *cert});
    creds = grpc::SslServerCredentials(ssl);
  } else {
    creds = grpc::InsecureServerCredentials();
  }

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options.listen, creds, &s->port_);
  builder.RegisterService(s->planner_service_.get());
  builder.RegisterService(s->models_service_.get());
  builder.SetMaxReceiveMessageSize(options.max_message_bytes);
  builder.SetMaxSendMessageSize(options.max_message_bytes);
  s->server_ = builder.BuildAndStart();
  if (!s->server_ || s->port_ == 0) {
    return absl::UnavailableError(absl::StrCat("listen: cannot bind ", options.listen));
  }
  s->server_->GetHealthCheckService()->SetServingStatus(true);
  s->server_->GetHealthCheckService()->SetServingStatus("sparseplan.v1.Planner", true);
  s->sweeper_ = std::thread([raw = s.get()] {
    while (!raw->stop_sweeper_) {
      for (int i = 0; i < 10 && !raw->stop_sweeper_; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
      raw->sessions_->SweepIdle(absl::Now());
    }
  });
  return s;
}

PlanningServer::~PlanningServer() {
  Drain();
  Wait();
}

void PlanningServer::Drain() {
  {
    absl::MutexLock lock(&drain_mu_);
    if (drained_) return;
    drained_ = true;
  }
  draining_ = true;
  if (server_) {
    server_->GetHealthCheckService()->SetServingStatus(false);
    // Unary calls already running finish; streams notice draining_ between messages; after the grace
    // period everything still open is cancelled.
    server_->Shutdown(std::chrono::system_clock::now() + absl::ToChronoSeconds(options_.drain_grace));
  }
  if (batcher_) batcher_->Shutdown();
  stop_sweeper_ = true;
  if (sweeper_.joinable()) sweeper_.join();
}

void PlanningServer::Wait() {
  if (server_) server_->Wait();
}

void PlanningServer::LogRpc(const RpcRecord& r) {
  if (!options_.log_requests) return;
  nlohmann::json line = {{"ts", absl::FormatTime(absl::RFC3339_full, absl::Now(), absl::UTCTimeZone())},
                         {"method", r.method},
                         {"peer", r.peer},
                         {"code", absl::StatusCodeToString(r.code)},
                         {"total_ms", r.total_ms}};
  if (!r.session.empty()) line["session"] = r.session;
  if (!r.model.empty()) line["model"] = r.model;
  if (r.queue_ms > 0) line["queue_ms"] = r.queue_ms;
  if (r.imagine_ms > 0) line["imagine_ms"] = r.imagine_ms;
  if (r.drop_ratio >= 0) line["drop_ratio"] = r.drop_ratio;
  const std::string text = line.dump() + "\n";
  absl::MutexLock lock(&log_mu_);
  std::fputs(text.c_str(), stderr);
}

}  // namespace sparseplan::server
