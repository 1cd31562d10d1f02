// The gRPC services: thin adapters from grpc::ServerContext + messages to PlannerCore and the model
// repository. Auth, deadlines, cancellation and status mapping happen here; logic does not.
#ifndef SPARSEPLAN_SERVER_SERVICES_H_
#define SPARSEPLAN_SERVER_SERVICES_H_

#include <atomic>
#include <functional>

#include "server/auth.h"
#include "server/planner_core.h"
#include "server/reply_gate.h"
#include "sparseplan/v1/models.grpc.pb.h"
#include "sparseplan/v1/planner.grpc.pb.h"

namespace sparseplan::server {

// Called once per finished RPC (structured log line, metrics).
struct RpcRecord {
  const char* method;
  std::string peer, session, model;
  absl::StatusCode code;
  double total_ms = 0, queue_ms = 0, imagine_ms = 0;
  float drop_ratio = -1;
  const char* goal_cache = nullptr;  // Rank/Plan with a session id: "hit" or "miss"
};

// The log/metrics name of how a request's goal was obtained (nullptr: no session id).
inline const char* GoalCacheName(GoalSource source) {
  return source == GoalSource::kCacheHit ? "hit" : source == GoalSource::kCacheMiss ? "miss" : nullptr;
}
using RpcObserver = std::function<void(const RpcRecord&)>;

class PlannerService final : public v1::Planner::Service {
 public:
  // Unary replies pass `gate` on their way out (a drain closes it around gRPC's shutdown).
  PlannerService(PlannerCore& core, const AuthPolicy& auth, const std::atomic<bool>& draining, ReplyGate& gate,
                 RpcObserver observer)
      : core_(core), auth_(auth), draining_(draining), gate_(gate), observer_(std::move(observer)) {}

  grpc::Status Rank(grpc::ServerContext* context, const v1::RankRequest* request, v1::RankResponse* response) override;
  grpc::Status Plan(grpc::ServerContext* context, const v1::PlanRequest* request, v1::PlanResponse* response) override;
  grpc::Status Stream(grpc::ServerContext* context,
                      grpc::ServerReaderWriter<v1::StreamResponse, v1::StreamRequest>* stream) override;

 private:
  template <typename Request, typename Response, typename Handler>
  grpc::Status Unary(const char* method, grpc::ServerContext* context, const Request& request, Response* response,
                     Handler handler);

  PlannerCore& core_;
  const AuthPolicy& auth_;
  const std::atomic<bool>& draining_;
  ReplyGate& gate_;
  RpcObserver observer_;
};

class ModelsService final : public v1::Models::Service {
 public:
  ModelsService(ModelRepository& models, const AuthPolicy& auth, RpcObserver observer)
      : models_(models), auth_(auth), observer_(std::move(observer)) {}

  grpc::Status List(grpc::ServerContext* context, const v1::ListModelsRequest* request,
                    v1::ListModelsResponse* response) override;
  grpc::Status Describe(grpc::ServerContext* context, const v1::DescribeModelRequest* request,
                        v1::ModelDescription* response) override;
  grpc::Status Load(grpc::ServerContext* context, const v1::LoadModelRequest* request,
                    v1::ModelDescription* response) override;
  grpc::Status Unload(grpc::ServerContext* context, const v1::UnloadModelRequest* request,
                      v1::UnloadModelResponse* response) override;

 private:
  ModelRepository& models_;
  const AuthPolicy& auth_;
  RpcObserver observer_;
};

// Fills a description of a hosted model.
void DescribeHosted(const HostedModel& hosted, v1::ModelDescription* out);

// The API key a gRPC caller presented.
std::string PresentedKey(const grpc::ServerContext& context);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_SERVICES_H_
