// PlanningServer: assembles the compute pool, model repository, batcher, sessions and the gRPC
// services (Planner, Models, Health, reflection) behind one listening port, with TLS and drain; and,
// when configured, the JSON gateway (the same APIs over HTTP/1.1) and the metrics/probe endpoint.
#ifndef SPARSEPLAN_SERVER_PLANNING_SERVER_H_
#define SPARSEPLAN_SERVER_PLANNING_SERVER_H_

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <memory>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "absl/time/time.h"
#include "server/admission.h"
#include "server/auth.h"
#include "server/batcher.h"
#include "server/call_record.h"
#include "server/http_listener.h"
#include "server/json_gateway.h"
#include "server/metrics.h"
#include "server/model_repository.h"
#include "server/planner_core.h"
#include "server/services.h"
#include "server/session_store.h"
#include "server/tls_options.h"

namespace sparseplan::server {

struct ServerOptions {
  std::string listen = "127.0.0.1:50051";  // host:port; port 0 picks a free port
  int compute_threads = 0;                 // 0: all cores
  ModelRepositoryOptions models;
  BatcherOptions batcher;
  SessionStoreOptions sessions;
  PlannerCoreOptions planner;
  AuthPolicy auth;
  TlsOptions tls;                                  // for the gRPC port and the JSON gateway alike
  bool allow_insecure_remote = false;              // serve plaintext on a non-loopback address
  int max_message_bytes = 64 << 20;                // also the largest JSON gateway request body
  absl::Duration drain_grace = absl::Seconds(10);  // in-flight work may finish within this on drain
  // On Drain, first stay fully serving this long while readiness (/readyz, gRPC health) already
  // reports not-ready, so load balancers stop routing here before new calls are refused.
  absl::Duration drain_delay = absl::ZeroDuration();
  bool log_requests = true;              // one JSON line per RPC on stderr
  std::string http_listen;               // JSON gateway host:port; "" (default): no gateway
  int http_threads = 16;                 // gateway workers: HTTP requests handled at once
  double http_header_timeout_s = 10;     // gateway: a request head must arrive within this
  double http_read_timeout_s = 30;       // gateway: a request body must arrive within this
  double http_keep_alive_timeout_s = 5;  // gateway: idle keep-alive connections close after this
  int http_max_connections = 1024;       // gateway: open connections (more are closed at once)
  // gRPC handler threads kept parked when idle. gRPC's sync server runs each call on its own thread and,
  // by default, ends a thread as soon as more than 2 are idle, so under steady concurrent load it creates
  // and destroys a thread per call; keeping up to this many idle ones removes that churn.
  int rpc_idle_threads = 64;
  // /metrics, /healthz, /readyz host:port (plain HTTP, no keys); "" (default): off. The
  // sparseplan-server binary's flag defaults to 127.0.0.1:9464.
  std::string metrics_listen;
  // sparseplan_build_info's labels; an empty cpu is filled with the instruction sets Eigen was built for.
  BuildInfo build;
};

// True for 127.0.0.0/8, localhost, ::1 (with or without brackets).
bool IsLoopbackAddress(const std::string& host_port);

class PlanningServer {
 public:
  // Loads models, binds the port and starts serving. InvalidArgument for bad options (a non-loopback
  // address without TLS, unreadable certificate files), Unavailable when the port cannot be bound.
  static absl::StatusOr<std::unique_ptr<PlanningServer>> Start(const ServerOptions& options);
  ~PlanningServer();

  int port() const { return port_; }
  // Bound ports of the JSON gateway and the metrics endpoint; 0 when that listener is off.
  int http_port() const { return gateway_ ? gateway_->port() : 0; }
  int metrics_port() const { return metrics_endpoint_ ? metrics_endpoint_->port() : 0; }

  // Graceful drain: health NOT_SERVING and /readyz 503 at once; after drain_delay, new calls get
  // UNAVAILABLE (HTTP 503), streams end with UNAVAILABLE, in-flight unary calls on both transports
  // finish (up to the grace period), then the engine and the metrics endpoint stop. Blocks;
  // idempotent.
  void Drain();
  // Blocks until the server has shut down.
  void Wait();

  PlannerCore& core() { return *core_; }
  ModelRepository& models() { return *models_; }
  Batcher& batcher() { return *batcher_; }
  const ServerMetrics& metrics() const { return *metrics_; }

  // OK when serving, not draining and at least one model is loaded; otherwise UNAVAILABLE saying why.
  // gRPC health reports the same (SERVING only when OK).
  absl::Status Readiness() const;

 private:
  PlanningServer() = default;
  // One finished call: a metrics record and (unless quiet) a JSON log line; `transport` is "grpc"
  // or "http" (the log line names it only for http, keeping the gRPC line as it was).
  void ObserveRpc(const RpcRecord& record, const char* transport);
  void LogRpc(const RpcRecord& record, const char* transport);
  // Feeds the batcher counters and session count into the metrics.
  void SampleEngine();
  // gRPC health: the overall status and sparseplan.v1.Planner follow Readiness() (SERVING only while a
  // model is loaded and the server is not draining); sparseplan.v1.Models is SERVING while the server is
  // up and not draining (models can be loaded through it when none is). Called at start, by the
  // housekeeping thread (so a model loaded or unloaded shows within 100 ms) and by Drain.
  void SyncHealth();

  ServerOptions options_;
  std::unique_ptr<ComputePool> pool_;
  std::unique_ptr<ModelRepository> models_;
  std::unique_ptr<ServerMetrics> metrics_;  // before batcher_: the batcher reports engine calls to it
  std::unique_ptr<Batcher> batcher_;
  std::unique_ptr<SessionStore> sessions_;
  std::unique_ptr<PlannerCore> core_;
  std::atomic<bool> serving_{false};               // every listener is up
  std::atomic<bool> terminating_{false};           // Drain has begun: not ready
  std::atomic<bool> draining_{false};              // new calls are refused
  Admission admission_{options_.auth, draining_};  // both transports' auth and drain checks
  ReplyGate reply_gate_;                           // closed by Drain around gRPC's shutdown
  std::unique_ptr<PlannerService> planner_service_;
  std::unique_ptr<ModelsService> models_service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  absl::Mutex drain_mu_;
  bool drained_ ABSL_GUARDED_BY(drain_mu_) = false;
  absl::Mutex health_mu_;
  // Last statuses set (-1 none, 0 NOT_SERVING, 1 SERVING): the planner's (and overall), the Models API's.
  int health_planner_ ABSL_GUARDED_BY(health_mu_) = -1;
  int health_models_ ABSL_GUARDED_BY(health_mu_) = -1;
  std::thread housekeeping_;  // idle-session sweeps and metrics samples
  absl::Notification stop_housekeeping_;
  std::unique_ptr<JsonGateway> gateway_;
  std::unique_ptr<HttpListener> metrics_endpoint_;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_PLANNING_SERVER_H_
