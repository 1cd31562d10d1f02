#include "server/services.h"

#include <chrono>
#include <cstdint>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "server/grpc_status.h"
#include "server/model_description.h"
#include "server/planning_call.h"
#include "server/status_mapping.h"

namespace sparseplan::server {
namespace {

std::string Metadata(const grpc::ServerContext& context, const char* key) {
  const auto& md = context.client_metadata();
  auto it = md.find(key);
  return it == md.end() ? "" : std::string(it->second.data(), it->second.size());
}

CallContext MakeCall(grpc::ServerContext* context) {
  CallContext call;
  call.client_id = context->peer();
  const auto deadline = context->deadline();
  if (deadline != std::chrono::system_clock::time_point::max()) call.deadline = absl::FromChrono(deadline);
  call.cancelled = [context] { return context->IsCancelled(); };
  return call;
}

// Maps a status and attaches the retry hint to the trailers.
grpc::Status Finish(grpc::ServerContext* context, const absl::Status& status) {
  const int64_t retry = RetryAfterMs(status);
  if (retry >= 0) context->AddTrailingMetadata("grpc-retry-pushback-ms", std::to_string(retry));
  return ToGrpcStatus(status);
}

enum class StreamRead { kMessage, kEnd, kUnparsable };

// ServerReaderWriter::Read is false both when the client half-closes (or cancels) and when a message
// arrives whose bytes do not parse. Protobuf clears a message before parsing into it, so a marker set
// before the read survives only when no message came: that tells the two apart.
StreamRead ReadRequest(grpc::ServerReaderWriter<v1::StreamResponse, v1::StreamRequest>* stream,
                       v1::StreamRequest* request) {
  constexpr int64_t kUnreadMarker = std::numeric_limits<int64_t>::min();
  request->Clear();
  request->mutable_observation()->mutable_observation()->set_timestep(kUnreadMarker);
  if (stream->Read(request)) return StreamRead::kMessage;
  const bool untouched =
      request->has_observation() && request->observation().observation().timestep() == kUnreadMarker;
  return untouched ? StreamRead::kEnd : StreamRead::kUnparsable;
}

absl::Status Unparsable(const char* which) {
  return absl::InvalidArgumentError(
      absl::StrCat("stream: ", which,
                   " does not parse as sparseplan.v1.StreamRequest (malformed or truncated protobuf "
                   "bytes, or a string field that is not valid UTF-8)"));
}

}  // namespace

std::string PresentedKey(const grpc::ServerContext& context) {
  return ExtractApiKey(Metadata(context, "x-api-key"), Metadata(context, "authorization"));
}

template <typename Request, typename Response>
grpc::Status PlannerService::Unary(const char* method, grpc::ServerContext* context, const Request& request,
                                   Response* response,
                                   absl::StatusOr<Response> (*run)(PlannerCore&, const Request&, CallContext,
                                                                   RpcRecord*)) {
  CallRecorder recorder(method, context->peer(), observer_);
  // A refused call is logged with the session and model it asked for too.
  recorder.record().session = request.session_id();
  recorder.record().model = request.model().name();
  absl::Status st = admission_.Admit(PresentedKey(*context), Role::kPlanning);
  if (st.ok()) {
    auto result = run(core_, request, MakeCall(context), &recorder.record());
    if (result.ok()) {
      *response = std::move(*result);
    } else {
      st = result.status();
    }
  }
  gate_.Pass();
  recorder.Report(st.code());
  return Finish(context, st);
}

grpc::Status PlannerService::Rank(grpc::ServerContext* context, const v1::RankRequest* request,
                                  v1::RankResponse* response) {
  return Unary("Rank", context, *request, response, &RankCall);
}

grpc::Status PlannerService::Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                                  v1::PlanResponse* response) {
  return Unary("Plan", context, *request, response, &PlanCall);
}

grpc::Status PlannerService::Stream(grpc::ServerContext* context,
                                    grpc::ServerReaderWriter<v1::StreamResponse, v1::StreamRequest>* stream) {
  CallRecorder recorder("Stream", context->peer(), observer_);
  auto done = [&](absl::Status st) {
    recorder.Report(st.code());
    return Finish(context, st);
  };
  if (absl::Status st =
          admission_.Admit(PresentedKey(*context), Role::kPlanning, Admission::OnDrain::kReconnect);
      !st.ok()) {
    return done(st);
  }

  v1::StreamRequest request;
  switch (ReadRequest(stream, &request)) {
    case StreamRead::kMessage:
      break;
    case StreamRead::kEnd:
      return done(absl::InvalidArgumentError("stream: closed before the open message"));
    case StreamRead::kUnparsable:
      return done(Unparsable("the first message"));
  }
  if (!request.has_open()) return done(absl::InvalidArgumentError("stream: the first message must be open"));
  CallContext call = MakeCall(context);
  v1::StreamResponse response;
  auto session = core_.Open(request.open(), call, response.mutable_opened());
  if (!session.ok()) return done(session.status());
  recorder.record().session = (*session)->id;
  recorder.record().model = (*session)->model->name;
  call.client_id = (*session)->id;  // fairness per robot, not per connection
  if (!stream->Write(response)) {
    core_.Close(**session);
    return done(absl::CancelledError("stream: client went away"));
  }
  absl::Status final_status = absl::OkStatus();
  while (true) {
    if (admission_.draining()) {
      final_status = absl::UnavailableError("server is draining; reconnect and resend goal and history");
      break;
    }
    const StreamRead read = ReadRequest(stream, &request);
    if (read == StreamRead::kUnparsable) {
      final_status = Unparsable("a message");
      break;
    }
    if (read == StreamRead::kEnd) break;  // client half-closed or cancelled
    if (!request.has_observation()) {
      final_status = absl::InvalidArgumentError("stream: only observation messages may follow open");
      break;
    }
    // Deadlines are per stream in gRPC; each observation gets the stream's remaining time.
    CallRecorder observed("Stream.Observe", context->peer(), observer_);
    observed.record().session = (*session)->id;
    observed.record().model = (*session)->model->name;
    auto reply = core_.Observe(**session, request.observation(), call);
    if (!reply.ok()) {
      observed.Report(reply.status().code());
      final_status = reply.status();
      break;
    }
    NoteImagination(reply->timings(), reply->imagination(), &observed.record());
    observed.Report(absl::StatusCode::kOk);
    response.Clear();
    *response.mutable_chunk() = std::move(*reply);
    if (!stream->Write(response)) break;
  }
  // A re-opened session starts only from what the client resends (SessionStore::Add), so nothing of
  // this one can be reused: free it now rather than holding its frames until the idle timeout (many
  // short streams would otherwise fill the store and refuse new sessions).
  core_.Close(**session);
  return done(final_status);
}

template <typename Response, typename Run>
grpc::Status ModelsService::Call(const char* method, grpc::ServerContext* context, const std::string& model,
                                 Role role, Response* response, Run run) {
  CallRecorder recorder(method, context->peer(), observer_);
  recorder.record().model = model;
  absl::Status st = admission_.Authorize(PresentedKey(*context), role);
  if (st.ok()) {
    absl::StatusOr<Response> result = run();
    if (result.ok()) {
      *response = std::move(*result);
    } else {
      st = result.status();
    }
  }
  recorder.Report(st.code());
  return Finish(context, st);
}

grpc::Status ModelsService::List(grpc::ServerContext* context, const v1::ListModelsRequest*,
                                 v1::ListModelsResponse* response) {
  return Call("Models.List", context, "", Role::kPlanning, response,
              [&]() -> absl::StatusOr<v1::ListModelsResponse> { return ListModels(models_); });
}

grpc::Status ModelsService::Describe(grpc::ServerContext* context, const v1::DescribeModelRequest* request,
                                     v1::ModelDescription* response) {
  return Call("Models.Describe", context, request->model().name(), Role::kPlanning, response,
              [&] { return DescribeModel(models_, request->model().name(), request->model().version()); });
}

grpc::Status ModelsService::Load(grpc::ServerContext* context, const v1::LoadModelRequest* request,
                                 v1::ModelDescription* response) {
  return Call("Models.Load", context, request->name(), Role::kAdmin, response,
              [&] { return LoadModel(models_, request->name(), request->version()); });
}

grpc::Status ModelsService::Unload(grpc::ServerContext* context, const v1::UnloadModelRequest* request,
                                   v1::UnloadModelResponse* response) {
  return Call("Models.Unload", context, request->model().name(), Role::kAdmin, response,
              [&]() -> absl::StatusOr<v1::UnloadModelResponse> {
                absl::Status st = models_.Unload(request->model().name(), request->model().version());
                if (!st.ok()) return st;
                return v1::UnloadModelResponse();
              });
}

}  // namespace sparseplan::server
