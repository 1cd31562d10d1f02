#include "client/planner_client.h"

#include <chrono>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace sparseplan::client {
namespace {

absl::StatusOr<std::string> ReadPem(const std::string& path, const char* field) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(field, ": cannot read '", path, "'"));
  std::stringstream ss;
  ss << in.rdbuf();
  if (ss.str().find("-----BEGIN") == std::string::npos) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": '", path, "' is not a PEM file"));
  }
  return ss.str();
}

std::string Seconds(absl::Duration d) { return absl::StrFormat("%.3fs", absl::ToDoubleSeconds(d)); }

absl::Status Validate(const PlannerClientOptions& o) {
  if (o.target.empty()) return absl::InvalidArgumentError("target: empty (expected host:port)");
  if (o.load_balancing != "round_robin" && o.load_balancing != "pick_first") {
    return absl::InvalidArgumentError(
        absl::StrCat("load_balancing: '", o.load_balancing, "' is not round_robin or pick_first"));
  }
  if (o.max_attempts < 1 || o.max_attempts > 5) {
    return absl::InvalidArgumentError(absl::StrCat("max_attempts: ", o.max_attempts, " outside 1..5"));
  }
  if (o.initial_backoff <= absl::ZeroDuration() || o.max_backoff < o.initial_backoff) {
    return absl::InvalidArgumentError(
        "initial_backoff, max_backoff: need 0 < initial_backoff <= max_backoff");
  }
  if (!(o.backoff_multiplier >= 1.0)) return absl::InvalidArgumentError("backoff_multiplier: must be >= 1");
  if (o.max_message_bytes <= 0) return absl::InvalidArgumentError("max_message_bytes: must be > 0");
  if (o.deadline <= absl::ZeroDuration()) return absl::InvalidArgumentError("deadline: must be > 0");
  if (o.tls_cert_file.empty() != o.tls_key_file.empty()) {
    return absl::InvalidArgumentError("tls_cert_file, tls_key_file: give both for mutual TLS, or neither");
  }
  if (o.min_reconnect_backoff <= absl::ZeroDuration() || o.max_reconnect_backoff < o.min_reconnect_backoff) {
    return absl::InvalidArgumentError(
        "min_reconnect_backoff, max_reconnect_backoff: need 0 < min_reconnect_backoff <= "
        "max_reconnect_backoff");
  }
  return absl::OkStatus();
}

}  // namespace

std::string ServiceConfigJson(const PlannerClientOptions& o) {
  // Unary methods only: a broken Planner.Stream is resumed by the robot (goal and history resent), not
  // replayed by the channel.
  const std::string names = R"([{"service":"sparseplan.v1.Planner","method":"Rank"},)"
                            R"({"service":"sparseplan.v1.Planner","method":"Plan"},)"
                            R"({"service":"sparseplan.v1.Models"},)"
                            R"({"service":"grpc.health.v1.Health","method":"Check"}])";
  const std::string balancing = absl::StrCat(R"("loadBalancingConfig":[{")", o.load_balancing, R"(":{}}],)");
  if (o.max_attempts <= 1) return absl::StrCat("{", balancing, R"("methodConfig":[{"name":)", names, "}]}");
  return absl::StrCat("{", balancing, R"("methodConfig":[{"name":)", names,
                      R"(,"retryPolicy":{"maxAttempts":)", o.max_attempts, R"(,"initialBackoff":")",
                      Seconds(o.initial_backoff), R"(","maxBackoff":")", Seconds(o.max_backoff),
                      R"(","backoffMultiplier":)", absl::StrFormat("%.3f", o.backoff_multiplier),
                      R"(,"retryableStatusCodes":["UNAVAILABLE"]}}]})");
}

absl::Status FromGrpcStatus(const grpc::Status& status, const std::string& rpc) {
  if (status.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                      absl::StrCat(rpc, ": ", status.error_message()));
}

absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeChannel(const PlannerClientOptions& options) {
  if (absl::Status st = Validate(options); !st.ok()) return st;
  std::shared_ptr<grpc::ChannelCredentials> creds;
  const bool tls = options.tls || !options.tls_ca_file.empty() || !options.tls_cert_file.empty();
  if (tls) {
    grpc::SslCredentialsOptions ssl;
    if (!options.tls_ca_file.empty()) {
      auto ca = ReadPem(options.tls_ca_file, "tls_ca_file");
      if (!ca.ok()) return ca.status();
      ssl.pem_root_certs = std::move(*ca);
    }
    if (!options.tls_cert_file.empty()) {
      auto cert = ReadPem(options.tls_cert_file, "tls_cert_file");
      if (!cert.ok()) return cert.status();
      auto key = ReadPem(options.tls_key_file, "tls_key_file");
      if (!key.ok()) return key.status();
      ssl.pem_cert_chain = std::move(*cert);
      ssl.pem_private_key = std::move(*key);
    }
    creds = grpc::SslCredentials(ssl);
  } else {
    creds = grpc::InsecureChannelCredentials();
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(options.max_message_bytes);
  args.SetMaxSendMessageSize(options.max_message_bytes);
  args.SetServiceConfigJSON(ServiceConfigJson(options));
  args.SetInt(GRPC_ARG_ENABLE_RETRIES, 1);
  if (options.keepalive_time > absl::ZeroDuration()) {
    args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS,
                static_cast<int>(absl::ToInt64Milliseconds(options.keepalive_time)));
    args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS,
                static_cast<int>(absl::ToInt64Milliseconds(options.keepalive_timeout)));
  }
  // After a lost connection (a restarted or replaced server), try again soon rather than after gRPC's
  // default 1 s that grows to 2 minutes. (GRPC_ARG_MIN_RECONNECT_BACKOFF_MS is the connect timeout, left
  // at its default.)
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS,
              static_cast<int>(absl::ToInt64Milliseconds(options.min_reconnect_backoff)));
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS,
              static_cast<int>(absl::ToInt64Milliseconds(options.max_reconnect_backoff)));
  if (!options.tls_server_name.empty()) args.SetSslTargetNameOverride(options.tls_server_name);
  return grpc::CreateCustomChannel(options.target, creds, args);
}

absl::StatusOr<std::unique_ptr<PlannerClient>> PlannerClient::Create(const PlannerClientOptions& options) {
  auto channel = MakeChannel(options);
  if (!channel.ok()) return channel.status();
  auto client = std::unique_ptr<PlannerClient>(new PlannerClient(options));
  client->channel_ = std::move(*channel);
  client->planner_ = v1::Planner::NewStub(client->channel_);
  client->models_ = v1::Models::NewStub(client->channel_);
  client->health_ = grpc::health::v1::Health::NewStub(client->channel_);
  return client;
}

std::unique_ptr<grpc::ClientContext> PlannerClient::MakeContext(absl::Duration deadline) const {
  auto context = std::make_unique<grpc::ClientContext>();
  if (deadline == absl::ZeroDuration()) deadline = options_.deadline;
  if (deadline != absl::InfiniteDuration()) {
    context->set_deadline(std::chrono::system_clock::now() + absl::ToChronoMicroseconds(deadline));
  }
  if (!options_.api_key.empty()) context->AddMetadata("x-api-key", options_.api_key);
  return context;
}

absl::StatusOr<v1::RankResponse> PlannerClient::Rank(const v1::RankRequest& request,
                                                     absl::Duration deadline) {
  auto context = MakeContext(deadline);
  v1::RankResponse response;
  if (absl::Status st = FromGrpcStatus(planner_->Rank(context.get(), request, &response), "Planner.Rank");
      !st.ok()) {
    return st;
  }
  return response;
}

absl::StatusOr<v1::PlanResponse> PlannerClient::Plan(const v1::PlanRequest& request,
                                                     absl::Duration deadline) {
  auto context = MakeContext(deadline);
  v1::PlanResponse response;
  if (absl::Status st = FromGrpcStatus(planner_->Plan(context.get(), request, &response), "Planner.Plan");
      !st.ok()) {
    return st;
  }
  return response;
}

absl::StatusOr<v1::ListModelsResponse> PlannerClient::ListModels(absl::Duration deadline) {
  auto context = MakeContext(deadline);
  v1::ListModelsResponse response;
  if (absl::Status st = FromGrpcStatus(models_->List(context.get(), {}, &response), "Models.List"); !st.ok())
    return st;
  return response;
}

absl::StatusOr<v1::ModelDescription> PlannerClient::DescribeModel(const v1::ModelRef& model,
                                                                  absl::Duration deadline) {
  auto context = MakeContext(deadline);
  v1::DescribeModelRequest request;
  *request.mutable_model() = model;
  v1::ModelDescription response;
  if (absl::Status st =
          FromGrpcStatus(models_->Describe(context.get(), request, &response), "Models.Describe");
      !st.ok()) {
    return st;
  }
  return response;
}

absl::StatusOr<v1::ModelDescription> PlannerClient::LoadModel(const v1::LoadModelRequest& request,
                                                              absl::Duration deadline) {
  auto context = MakeContext(deadline);
  v1::ModelDescription response;
  if (absl::Status st = FromGrpcStatus(models_->Load(context.get(), request, &response), "Models.Load");
      !st.ok()) {
    return st;
  }
  return response;
}

absl::Status PlannerClient::UnloadModel(const v1::ModelRef& model, absl::Duration deadline) {
  auto context = MakeContext(deadline);
  v1::UnloadModelRequest request;
  *request.mutable_model() = model;
  v1::UnloadModelResponse response;
  return FromGrpcStatus(models_->Unload(context.get(), request, &response), "Models.Unload");
}

absl::StatusOr<std::string> PlannerClient::Health(const std::string& service, absl::Duration deadline) {
  auto context = MakeContext(deadline);
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  if (absl::Status st = FromGrpcStatus(health_->Check(context.get(), request, &response), "Health.Check");
      !st.ok()) {
    return st;
  }
  return grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status());
}

std::unique_ptr<grpc::ClientContext> PlannerClient::MakeStreamContext(absl::Duration deadline) const {
  std::unique_ptr<grpc::ClientContext> context = MakeContext(deadline);
  context->set_wait_for_ready(options_.stream_wait_for_ready);
  return context;
}

std::unique_ptr<StreamCall> PlannerClient::Stream(grpc::ClientContext* context) {
  return planner_->Stream(context);
}

bool PlannerClient::WaitForConnected(absl::Duration timeout) {
  return channel_->WaitForConnected(std::chrono::system_clock::now() + absl::ToChronoMicroseconds(timeout));
}

}  // namespace sparseplan::client
