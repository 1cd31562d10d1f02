// The gRPC services: thin adapters from grpc::ServerContext + messages to PlannerCore and the model
// repository. The API key, deadline and cancellation are read from the context, and statuses mapped,
// here; admission (server/admission.h), the call record (server/call_record.h, planning_call.h) and the
// model descriptions (server/model_description.h) are shared with the JSON gateway.
#ifndef SPARSEPLAN_SERVER_SERVICES_H_
#define SPARSEPLAN_SERVER_SERVICES_H_

#include <string>

#include "server/admission.h"
#include "server/call_record.h"
#include "server/planner_core.h"
#include "server/reply_gate.h"
#include "sparseplan/v1/models.grpc.pb.h"
#include "sparseplan/v1/planner.grpc.pb.h"

namespace sparseplan::server {

class PlannerService final : public v1::Planner::Service {
 public:
  // Unary replies pass `gate` on their way out (a drain closes it around gRPC's shutdown). The borrowed
  // objects must outlive the service; `observer` gets one record per call.
  PlannerService(PlannerCore& core, const Admission& admission, ReplyGate& gate, RpcObserver observer)
      : core_(core), admission_(admission), gate_(gate), observer_(std::move(observer)) {}

  grpc::Status Rank(grpc::ServerContext* context, const v1::RankRequest* request,
                    v1::RankResponse* response) override;
  grpc::Status Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                    v1::PlanResponse* response) override;
  grpc::Status Stream(grpc::ServerContext* context,
                      grpc::ServerReaderWriter<v1::StreamResponse, v1::StreamRequest>* stream) override;

 private:
  // Rank and Plan: admission, `run` (RankCall or PlanCall), the reply gate, the record, the status.
  template <typename Request, typename Response>
  grpc::Status Unary(const char* method, grpc::ServerContext* context, const Request& request,
                     Response* response,
                     absl::StatusOr<Response> (*run)(PlannerCore&, const Request&, CallContext, RpcRecord*));

  PlannerCore& core_;
  const Admission& admission_;
  ReplyGate& gate_;
  RpcObserver observer_;
};

class ModelsService final : public v1::Models::Service {
 public:
  // Models calls are served while draining (gRPC's shutdown ends them). The borrowed objects must outlive
  // the service.
  ModelsService(ModelRepository& models, const Admission& admission, RpcObserver observer)
      : models_(models), admission_(admission), observer_(std::move(observer)) {}

  grpc::Status List(grpc::ServerContext* context, const v1::ListModelsRequest* request,
                    v1::ListModelsResponse* response) override;
  grpc::Status Describe(grpc::ServerContext* context, const v1::DescribeModelRequest* request,
                        v1::ModelDescription* response) override;
  grpc::Status Load(grpc::ServerContext* context, const v1::LoadModelRequest* request,
                    v1::ModelDescription* response) override;
  grpc::Status Unload(grpc::ServerContext* context, const v1::UnloadModelRequest* request,
                      v1::UnloadModelResponse* response) override;

 private:
  // One Models call: the key check, `run` (returning the response or the error), the record, the status.
  template <typename Response, typename Run>
  grpc::Status Call(const char* method, grpc::ServerContext* context, const std::string& model, Role role,
                    Response* response, Run run);

  ModelRepository& models_;
  const Admission& admission_;
  RpcObserver observer_;
};

// The API key a gRPC caller presented.
std::string PresentedKey(const grpc::ServerContext& context);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_SERVICES_H_
