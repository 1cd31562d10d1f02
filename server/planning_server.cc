#include "server/planning_server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/server_credentials.h>
#include <grpcpp/security/tls_certificate_provider.h>
#include <grpcpp/security/tls_credentials_options.h>
#include <malloc.h>
#include <openssl/ssl.h>

#include <Eigen/Core>
#include <algorithm>
#include <memory>
#include <string_view>

#include "absl/strings/str_cat.h"
#include "nlohmann/json.hpp"
#include "server/log.h"
#include "server/metrics_endpoint.h"
#include "server/openssl_context.h"
#include "server/parse_error_interceptor.h"

namespace sparseplan::server {
namespace {

// gRPC's TLS credentials over the certificate files, watched for rotation (every reload_interval_s), with
// client certificates verified against client_ca_file when one is given. The files are checked first
// with OpenSSL, as the gateway's are (ConfigureServerTls), so an unreadable file or a key that does not
// match fails here, naming the flag, rather than at the first handshake.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> GrpcTlsCredentials(const TlsOptions& tls) {
  {
    std::unique_ptr<SSL_CTX, decltype(&SSL_CTX_free)> check(SSL_CTX_new(TLS_server_method()), SSL_CTX_free);
    std::string error;
    if (check == nullptr || !ConfigureServerTls(tls, *check, &error)) {
      return absl::InvalidArgumentError(error.empty() ? "tls-cert: " + OpenSslError() : error);
    }
  }
  const unsigned interval = static_cast<unsigned>(std::max(1, tls.reload_interval_s));
  auto provider = tls.client_ca_file.empty()
                      ? std::make_shared<grpc::experimental::FileWatcherCertificateProvider>(
                            tls.key_file, tls.cert_file, interval)
                      : std::make_shared<grpc::experimental::FileWatcherCertificateProvider>(
                            tls.key_file, tls.cert_file, tls.client_ca_file, interval);
  grpc::experimental::TlsServerCredentialsOptions options(provider);
  options.watch_identity_key_cert_pairs();
  if (!tls.client_ca_file.empty()) {
    options.watch_root_certs();
    options.set_cert_request_type(tls.require_client_cert
                                      ? GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY
                                      : GRPC_SSL_REQUEST_CLIENT_CERTIFICATE_AND_VERIFY);
  } else {
    options.set_cert_request_type(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
  }
  return grpc::experimental::TlsServerCredentials(options);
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
    return absl::InvalidArgumentError(
        absl::StrCat("listen: refusing plaintext on non-loopback address ", options.listen,
                     "; configure --tls-cert/--tls-key or pass --allow-insecure-remote"));
  }
  // Addresses are checked before anything slow (model loads) happens.
  for (const auto& [flag, address] : {std::pair{"http-listen", &options.http_listen},
                                      std::pair{"metrics-listen", &options.metrics_listen}}) {
    std::string host;
    int port = 0;
    if (address->empty()) continue;
    if (absl::Status st = ParseHostPort(*address, flag, &host, &port); !st.ok()) return st;
  }
  if (!tls && !options.http_listen.empty() && !IsLoopbackAddress(options.http_listen) &&
      !options.allow_insecure_remote) {
    return absl::InvalidArgumentError(
        absl::StrCat("http-listen: refusing plaintext on non-loopback address ", options.http_listen,
                     "; configure --tls-cert/--tls-key or pass --allow-insecure-remote"));
  }
  if (options.tls.require_client_cert && options.tls.client_ca_file.empty()) {
    return absl::InvalidArgumentError("tls: --tls-require-client-cert needs --tls-client-ca");
  }
  auto s = std::unique_ptr<PlanningServer>(new PlanningServer());
  s->options_ = options;
  s->pool_ = std::make_unique<ComputePool>(options.compute_threads > 0 ? options.compute_threads
                                                                       : ComputePool::DefaultThreads());
  BuildInfo build = options.build;
  if (build.cpu.empty()) build.cpu = Eigen::SimdInstructionSetsInUse();
  s->metrics_ = std::make_unique<ServerMetrics>(build);
  BatcherOptions batcher = options.batcher;
  batcher.engine_call_observer = [metrics = s->metrics_.get()](int jobs, int64_t rows) {
    metrics->ObserveEngineCall(jobs, rows);
  };
  s->batcher_ = std::make_unique<Batcher>(batcher, *s->pool_);
  s->sessions_ = std::make_unique<SessionStore>(options.sessions);
  // The probe endpoint comes up before the (possibly slow) model loads: live, not yet ready.
  if (!options.metrics_listen.empty()) {
    MetricsEndpointHooks hooks;
    hooks.scrape = [raw = s.get()] {
      raw->SampleEngine();
      return raw->metrics_->Text();
    };
    hooks.readiness = [raw = s.get()] { return raw->Readiness(); };
    auto endpoint = StartMetricsEndpoint(options.metrics_listen, std::move(hooks));
    if (!endpoint.ok()) return endpoint.status();
    s->metrics_endpoint_ = std::move(*endpoint);
  }
  auto models = ModelRepository::Create(options.models, *s->pool_);
  if (!models.ok()) return models.status();
  s->models_ = std::move(*models);
  // Cached goals of Rank/Plan sessions expire like Stream sessions.
  PlannerCoreOptions planner = options.planner;
  planner.goal_cache.idle_timeout = options.sessions.idle_timeout;
  s->core_ = std::make_unique<PlannerCore>(planner, *s->models_, *s->batcher_, *s->sessions_);
  // A model version that stops being served (unloaded or replaced) takes its cached goals along.
  s->models_->SetRetireListener([raw = s.get()](const std::string& name, const std::string& version) {
    raw->core_->goal_cache().DropModel(name, version);
  });
  RpcObserver observer = [raw = s.get()](const RpcRecord& r) { raw->ObserveRpc(r, "grpc"); };
  s->planner_service_ = std::make_unique<PlannerService>(*s->core_, s->admission_, s->reply_gate_, observer);
  s->models_service_ = std::make_unique<ModelsService>(*s->models_, s->admission_, observer);

  std::shared_ptr<grpc::ServerCredentials> creds = grpc::InsecureServerCredentials();
  if (tls) {
    auto tls_creds = GrpcTlsCredentials(options.tls);
    if (!tls_creds.ok()) return tls_creds.status();
    creds = std::move(*tls_creds);
  }

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  // gRPC sets SO_REUSEPORT by default: a second server on the same port would start and silently
  // share its connections. Refuse, like the HTTP listeners.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  builder.AddListeningPort(options.listen, creds, &s->port_);
  builder.RegisterService(s->planner_service_.get());
  builder.RegisterService(s->models_service_.get());
  {
    std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> interceptors;
    interceptors.push_back(std::make_unique<ParseErrorInterceptorFactory>());
    builder.experimental().SetInterceptorCreators(std::move(interceptors));
  }
  builder.SetMaxReceiveMessageSize(options.max_message_bytes);
  builder.SetMaxSendMessageSize(options.max_message_bytes);
  builder.SetSyncServerOption(grpc::ServerBuilder::SyncServerOption::MIN_POLLERS, 2);
  builder.SetSyncServerOption(grpc::ServerBuilder::SyncServerOption::MAX_POLLERS,
                              std::max(2, options.rpc_idle_threads));
  s->server_ = builder.BuildAndStart();
  if (!s->server_ || s->port_ == 0) {
    return absl::UnavailableError(absl::StrCat("listen: cannot bind ", options.listen));
  }
  if (!options.http_listen.empty()) {
    HttpListenerOptions http;
    http.listen = options.http_listen;
    http.flag = "http-listen";
    http.tls = options.tls;
    http.threads = options.http_threads;
    http.header_timeout_s = options.http_header_timeout_s;
    http.read_timeout_s = options.http_read_timeout_s;
    http.keep_alive_timeout_s = options.http_keep_alive_timeout_s;
    http.max_connections = options.http_max_connections;
    http.max_body_bytes = static_cast<size_t>(options.max_message_bytes);
    auto gateway = JsonGateway::Start(http, *s->core_, *s->models_, s->admission_,
                                      [raw = s.get()](const RpcRecord& r) { raw->ObserveRpc(r, "http"); });
    if (!gateway.ok()) return gateway.status();
    s->gateway_ = std::move(*gateway);
  }
  s->housekeeping_ = std::thread([raw = s.get()] {
    // Metrics and health every 100 ms, idle sweeps every second.
    for (int tick = 1; !raw->stop_housekeeping_.WaitForNotificationWithTimeout(absl::Milliseconds(100));
         ++tick) {
      raw->SampleEngine();
      raw->SyncHealth();
      if (tick % 10 == 0) {
        raw->sessions_->SweepIdle(absl::Now());
        raw->core_->goal_cache().SweepIdle(absl::Now());
        // Memory freed by bursts (a thousand streams' call buffers) stays in glibc's free lists, and
        // resident, until trimmed: give it back to the system.
        malloc_trim(0);
      }
    }
  });
  s->serving_ = true;
  s->SyncHealth();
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
  terminating_ = true;  // /readyz answers 503 from here on
  SyncHealth();
  if (serving_ && options_.drain_delay > absl::ZeroDuration()) absl::SleepFor(options_.drain_delay);
  const absl::Time deadline = absl::Now() + options_.drain_grace;
  // Unary replies (refusals included) wait from here until gRPC's GOAWAY has reached the clients
  // (server/reply_gate.h says why); calls already on the wire get a moment to reach a handler.
  const absl::Duration in_transit = std::min(absl::Milliseconds(20), options_.drain_grace / 4);
  const absl::Duration goaway = std::min(absl::Milliseconds(100), options_.drain_grace / 4);
  if (server_) reply_gate_.Close();
  draining_ = true;
  if (server_) {
    absl::SleepFor(in_transit);
    std::thread reopen([this, goaway] {
      absl::SleepFor(goaway);
      reply_gate_.Open();
    });
    // Unary calls already running finish; streams notice draining_ between messages; after the grace
    // period everything still open is cancelled.
    server_->Shutdown(absl::ToChronoTime(deadline));
    reopen.join();
  }
  // HTTP calls ran alongside; they get what is left of the same grace period.
  if (gateway_) gateway_->Shutdown(deadline);
  if (batcher_) batcher_->Shutdown();
  if (!stop_housekeeping_.HasBeenNotified()) stop_housekeeping_.Notify();
  if (housekeeping_.joinable()) housekeeping_.join();
  if (metrics_endpoint_) metrics_endpoint_->Stop();
}

void PlanningServer::Wait() {
  if (server_) server_->Wait();
}

absl::Status PlanningServer::Readiness() const {
  if (!serving_) return absl::UnavailableError("starting: loading models");
  if (terminating_) return absl::UnavailableError("draining: shutting down");
  if (!models_->HasModels()) return absl::UnavailableError("no model loaded");
  return absl::OkStatus();
}

void PlanningServer::SyncHealth() {
  if (!server_) return;
  const int planner = Readiness().ok() ? 1 : 0;
  const int models = serving_ && !terminating_ ? 1 : 0;
  absl::MutexLock lock(&health_mu_);
  if (planner == health_planner_ && models == health_models_) return;
  health_planner_ = planner;
  health_models_ = models;
  grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService();
  // The bool overload sets every service registered so far, so the named services follow it.
  health->SetServingStatus(planner == 1);
  health->SetServingStatus("sparseplan.v1.Planner", planner == 1);
  health->SetServingStatus("sparseplan.v1.Models", models == 1);
}

void PlanningServer::SampleEngine() {
  metrics_->Sample(batcher_->counters(), batcher_->queued_jobs(), sessions_->size());
  metrics_->SampleGoalCache(core_->goal_cache().counters());
}

void PlanningServer::ObserveRpc(const RpcRecord& r, const char* transport) {
  metrics_->RecordRpc(r, transport);
  LogRpc(r, transport);
}

void PlanningServer::LogRpc(const RpcRecord& r, const char* transport) {
  // One line per call, not per Stream observation (robots observe at their control rate: the metrics
  // count those).
  if (!options_.log_requests || std::string_view(r.method) == "Stream.Observe") return;
  nlohmann::json line = {{"method", r.method},
                         {"peer", r.peer},
                         {"code", absl::StatusCodeToString(r.code)},
                         {"total_ms", r.total_ms}};
  if (std::string_view(transport) != "grpc") line["transport"] = transport;
  if (!r.session.empty()) line["session"] = r.session;
  if (!r.model.empty()) line["model"] = r.model;
  if (r.queue_ms > 0) line["queue_ms"] = r.queue_ms;
  if (r.imagine_ms > 0) line["imagine_ms"] = r.imagine_ms;
  if (r.drop_ratio >= 0) line["drop_ratio"] = r.drop_ratio;
  if (r.goal_cache != nullptr) line["goal_cache"] = r.goal_cache;
  // Session ids and model names come from clients: the log replaces invalid UTF-8.
  Log(LogLevel::kInfo, "call", line);
}

}  // namespace sparseplan::server
