#include "server/services.h"

#include <chrono>
#include <cstdint>
#include <limits>

#include "absl/strings/str_cat.h"
#include "server/status_mapping.h"

namespace sparseplan::server {
namespace {

using Clock = std::chrono::steady_clock;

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
  return absl::InvalidArgumentError(absl::StrCat(
      "stream: ", which, " does not parse as sparseplan.v1.StreamRequest (malformed or truncated protobuf "
      "bytes, or a string field that is not valid UTF-8)"));
}

}  // namespace

std::string PresentedKey(const grpc::ServerContext& context) {
  return ExtractApiKey(Metadata(context, "x-api-key"), Metadata(context, "authorization"));
}

// The shared shape of Rank and Plan: auth, drain check, the core handler, the log record, the status.
template <typename Request, typename Response, typename Handler>
grpc::Status PlannerService::Unary(const char* method, grpc::ServerContext* context, const Request& request,
                                   Response* response, Handler handler) {
  const auto t0 = Clock::now();
  RpcRecord rec{method, context->peer(), request.session_id(), request.model().name(), absl::StatusCode::kOk};
  absl::Status st = auth_.Check(PresentedKey(*context), Role::kPlanning);
  if (st.ok() && draining_) st = absl::UnavailableError("server is draining; retry on another replica");
  if (st.ok()) {
    GoalSource goal_source = GoalSource::kEncoded;
    CallContext call = MakeCall(context);
    call.goal_source = &goal_source;
    auto result = handler(request, call);
    rec.goal_cache = GoalCacheName(goal_source);
    if (result.ok()) {
      *response = std::move(*result);
      rec.queue_ms = response->timings().queue_ms();
      rec.imagine_ms = response->timings().imagine_ms();
      rec.drop_ratio = response->imagination().drop_ratio();
    } else {
      st = result.status();
    }
  }
  gate_.Pass();
  rec.code = st.code();
  rec.total_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  if (observer_) observer_(rec);
  return Finish(context, st);
}

grpc::Status PlannerService::Rank(grpc::ServerContext* context, const v1::RankRequest* request,
                                  v1::RankResponse* response) {
  return Unary("Rank", context, *request, response,
               [this](const v1::RankRequest& r, const CallContext& call) { return core_.Rank(r, call); });
}

grpc::Status PlannerService::Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                                  v1::PlanResponse* response) {
  return Unary("Plan", context, *request, response,
               [this](const v1::PlanRequest& r, const CallContext& call) { return core_.Plan(r, call); });
}

grpc::Status PlannerService::Stream(grpc::ServerContext* context,
                                    grpc::ServerReaderWriter<v1::StreamResponse, v1::StreamRequest>* stream) {
  const auto opened_at = Clock::now();
  RpcRecord rec{"Stream", context->peer(), "", "", absl::StatusCode::kOk};
  auto done = [&](absl::Status st) {
    rec.code = st.code();
    rec.total_ms = std::chrono::duration<double, std::milli>(Clock::now() - opened_at).count();
    if (observer_) observer_(rec);
    return Finish(context, st);
  };
  if (absl::Status st = auth_.Check(PresentedKey(*context), Role::kPlanning); !st.ok()) return done(st);
  if (draining_) return done(absl::UnavailableError("server is draining; reconnect to another replica"));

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
  rec.session = (*session)->id;
  rec.model = (*session)->model->name;
  call.client_id = (*session)->id;  // fairness per robot, not per connection
  if (!stream->Write(response)) {
    core_.Close(**session);
    return done(absl::CancelledError("stream: client went away"));
  }
  absl::Status final_status = absl::OkStatus();
  while (true) {
    if (draining_) {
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
    auto reply = core_.Observe(**session, request.observation(), call);
    if (!reply.ok()) {
      final_status = reply.status();
      break;
    }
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

void DescribeHosted(const HostedModel& hosted, v1::ModelDescription* out) {
  const io::ModelConfig& c = hosted.model->config();
  out->set_name(hosted.name);
  out->set_version(hosted.version);
  out->set_state("READY");
  out->set_image_size(c.encoder.image_size);
  out->set_num_patches(c.num_patches());
  out->set_num_hist(c.predictor.num_hist);
  out->set_frameskip(c.frameskip);
  out->set_action_dim(c.action.dim);
  out->set_proprio_dim(c.proprio.dim);
  for (float v : c.action.low) out->add_action_low(v);
  for (float v : c.action.high) out->add_action_high(v);
  out->set_encoder_variant(c.encoder.variant == io::EncoderVariant::kDinoV2 ? "dinov2" : "dino_v1");
  out->set_pos_embedding(c.predictor.pos_embedding == io::PosEmbedding::kFrame ? "frame" : "spatiotemporal");
  out->set_predictor_depth(c.predictor.depth);
  out->set_alpha(c.alpha);
  out->set_source(hosted.source);
}

grpc::Status ModelsService::List(grpc::ServerContext* context, const v1::ListModelsRequest*,
                                 v1::ListModelsResponse* response) {
  absl::Status st = auth_.Check(PresentedKey(*context), Role::kPlanning);
  if (st.ok()) {
    for (const auto& m : models_.List()) DescribeHosted(*m, response->add_models());
  }
  if (observer_) observer_({"Models.List", context->peer(), "", "", st.code()});
  return Finish(context, st);
}

grpc::Status ModelsService::Describe(grpc::ServerContext* context, const v1::DescribeModelRequest* request,
                                     v1::ModelDescription* response) {
  absl::Status st = auth_.Check(PresentedKey(*context), Role::kPlanning);
  if (st.ok()) {
    auto m = models_.Get(request->model().name(), request->model().version());
    if (m.ok()) {
      DescribeHosted(**m, response);
    } else {
      st = m.status();
    }
  }
  if (observer_) observer_({"Models.Describe", context->peer(), "", request->model().name(), st.code()});
  return Finish(context, st);
}

grpc::Status ModelsService::Load(grpc::ServerContext* context, const v1::LoadModelRequest* request,
                                 v1::ModelDescription* response) {
  absl::Status st = auth_.Check(PresentedKey(*context), Role::kAdmin);
  if (st.ok()) {
    auto m = models_.Load(request->name(), request->version());
    if (m.ok()) {
      DescribeHosted(**m, response);
    } else {
      st = m.status();
    }
  }
  if (observer_) observer_({"Models.Load", context->peer(), "", request->name(), st.code()});
  return Finish(context, st);
}

grpc::Status ModelsService::Unload(grpc::ServerContext* context, const v1::UnloadModelRequest* request,
                                   v1::UnloadModelResponse*) {
  absl::Status st = auth_.Check(PresentedKey(*context), Role::kAdmin);
  if (st.ok()) st = models_.Unload(request->model().name(), request->model().version());
  if (observer_) observer_({"Models.Unload", context->peer(), "", request->model().name(), st.code()});
  return Finish(context, st);
}

}  // namespace sparseplan::server
