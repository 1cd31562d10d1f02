// PlanningServer: assembles the compute pool, model repository, batcher, sessions and the gRPC
// services (Planner, Models, Health, reflection) behind one listening port, with TLS and drain.
#ifndef SPARSEPLAN_SERVER_PLANNING_SERVER_H_
#define SPARSEPLAN_SERVER_PLANNING_SERVER_H_

#include <atomic>
#include <memory>
#include <string>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "server/auth.h"
#include "server/batcher.h"
#include "server/model_repository.h"
#include "server/planner_core.h"
#include "server/services.h"
#include "server/session_store.h"

namespace sparseplan::server {

struct TlsOptions {
  std::string cert_file;       // PEM server certificate chain; empty: no TLS
  std::string key_file;        // PEM private key
  std::string client_ca_file;  // PEM CA that client certificates must chain to (mutual TLS)
  bool require_client_cert = false;
};

struct ServerOptions {
  std::string listen = "127.0.0.1:50051";  // host:port; port 0 picks a free port
  int compute_threads = 0;                 // 0: all cores
  ModelRepositoryOptions models;
  BatcherOptions batcher;
  SessionStoreOptions sessions;
  PlannerCoreOptions planner;
  AuthPolicy auth;
  TlsOptions tls;
  bool allow_insecure_remote = false;       // serve plaintext on a non-loopback address
  int max_message_bytes = 64 << 20;
  absl::Duration drain_grace = absl::Seconds(10);  // in-flight work may finish within this on drain
  bool log_requests = true;                 // one JSON line per RPC on stderr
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
  // Graceful drain: health NOT_SERVING, new calls get UNAVAILABLE, streams end with UNAVAILABLE,
  // in-flight unary calls finish (up to the grace period), then the engine stops. Idempotent.
  void Drain();
  // Blocks until the server has shut down.
  void Wait();

  PlannerCore& core() { return *core_; }
  ModelRepository& models() { return *models_; }
  Batcher& batcher() { return *batcher_; }

 private:
  PlanningServer() = default;
  void LogRpc(const RpcRecord& record);

  ServerOptions options_;
  std::unique_ptr<ComputePool> pool_;
  std::unique_ptr<ModelRepository> models_;
  std::unique_ptr<Batcher> batcher_;
  std::unique_ptr<SessionStore> sessions_;
  std::unique_ptr<PlannerCore> core_;
  std::atomic<bool> draining_{false};
  std::unique_ptr<PlannerService> planner_service_;
  std::unique_ptr<ModelsService> models_service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  absl::Mutex drain_mu_;
  bool drained_ ABSL_GUARDED_BY(drain_mu_) = false;
  absl::Mutex log_mu_;
  std::thread sweeper_;
  std::atomic<bool> stop_sweeper_{false};
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_PLANNING_SERVER_H_
