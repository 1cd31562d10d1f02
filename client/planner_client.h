// PlannerClient: a connection to a sparseplan server (Planner, Models, Health) with the channel set up
// the way a robot needs it: TLS or mutual TLS, an API key on every call, keepalive pings, message size
// limits, a deadline on every unary call, and retries with exponential backoff for UNAVAILABLE only
// (through gRPC's service config, so they are transparent and honour the call's deadline), and
// round-robin load balancing over every address the target resolves to (a headless Kubernetes Service,
// or "ipv4:10.0.0.1:50051,10.0.0.2:50051"): each new call, Planner.Stream included, goes to the next
// ready replica, and a lost replica's calls move to the others.
//
// Errors are absl::Status values whose message starts with the RPC ("Planner.Rank: ...") and keeps the
// server's message (which names the offending field for INVALID_ARGUMENT).
#ifndef SPARSEPLAN_CLIENT_PLANNER_CLIENT_H_
#define SPARSEPLAN_CLIENT_PLANNER_CLIENT_H_

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "sparseplan/v1/models.grpc.pb.h"
#include "sparseplan/v1/planner.grpc.pb.h"

namespace sparseplan::client {

struct PlannerClientOptions {
  std::string target = "127.0.0.1:50051";  // host:port (any gRPC target URI, several addresses included)
  // gRPC load-balancing policy over the target's addresses: "round_robin" (default: calls spread over
  // every replica) or "pick_first" (gRPC's own default: every call of the channel to one address).
  std::string load_balancing = "round_robin";
  std::string api_key;  // sent as "x-api-key" on every call; empty: none

  // TLS is on when `tls` is set or any tls_* file is given.
  bool tls = false;
  std::string tls_ca_file;      // PEM roots the server's certificate must chain to; empty: system roots
  std::string tls_cert_file;    // PEM client certificate chain, for mutual TLS (with tls_key_file)
  std::string tls_key_file;     // PEM client private key
  std::string tls_server_name;  // name expected in the server's certificate; empty: the target's host

  int max_message_bytes = 64 << 20;                      // largest message sent or received
  absl::Duration keepalive_time = absl::Seconds(30);     // ping interval while calls are active; 0: off
  absl::Duration keepalive_timeout = absl::Seconds(10);  // a ping unanswered this long breaks the connection
  absl::Duration deadline = absl::Seconds(30);           // default deadline of each unary call (all attempts)

  // Retries of unary calls (never of Planner.Stream, which robots resume themselves) on UNAVAILABLE.
  int max_attempts = 5;  // total attempts, 1..5 (gRPC caps at 5); 1 disables retries
  absl::Duration initial_backoff = absl::Milliseconds(100);
  absl::Duration max_backoff = absl::Seconds(2);
  double backoff_multiplier = 2.0;
  // Planner.Stream calls wait for the channel to (re)connect rather than failing at once while it is
  // down, so the waiting call itself drives the reconnection and a restarted server is picked up as
  // soon as it listens; the robot bounds the wait with its own open timeout.
  bool stream_wait_for_ready = true;
  // Backoff between the channel's connection attempts after a connection is lost.
  absl::Duration min_reconnect_backoff = absl::Milliseconds(100);
  absl::Duration max_reconnect_backoff = absl::Seconds(2);
};

// The gRPC service config (JSON) that `options` implies: the load-balancing policy and the retry policy
// of the unary methods.
std::string ServiceConfigJson(const PlannerClientOptions& options);

// A channel with `options`' credentials, limits, keepalive, retry policy and reconnect backoff (it
// connects lazily). InvalidArgument naming the option for bad settings, NotFound for unreadable TLS files.
absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeChannel(const PlannerClientOptions& options);

// grpc::Status -> absl::Status with the same code and "<rpc>: <message>".
absl::Status FromGrpcStatus(const grpc::Status& status, const std::string& rpc);

using StreamCall = grpc::ClientReaderWriter<v1::StreamRequest, v1::StreamResponse>;

// Thread-safe: calls may run concurrently from many threads over the one channel.
class PlannerClient {
 public:
  // Builds the channel (it connects lazily). InvalidArgument naming the option for bad settings,
  // NotFound for unreadable TLS files.
  static absl::StatusOr<std::unique_ptr<PlannerClient>> Create(const PlannerClientOptions& options);

  // Unary calls; `deadline` of zero means options.deadline. Block until the answer or the deadline.
  absl::StatusOr<v1::RankResponse> Rank(const v1::RankRequest& request, absl::Duration deadline = {});
  absl::StatusOr<v1::PlanResponse> Plan(const v1::PlanRequest& request, absl::Duration deadline = {});
  absl::StatusOr<v1::ListModelsResponse> ListModels(absl::Duration deadline = {});
  absl::StatusOr<v1::ModelDescription> DescribeModel(const v1::ModelRef& model, absl::Duration deadline = {});
  absl::StatusOr<v1::ModelDescription> LoadModel(const v1::LoadModelRequest& request,
                                                 absl::Duration deadline = {});
  absl::Status UnloadModel(const v1::ModelRef& model, absl::Duration deadline = {});
  // grpc.health.v1.Health/Check for `service` ("" = the whole server): "SERVING", "NOT_SERVING", ...
  absl::StatusOr<std::string> Health(const std::string& service = "", absl::Duration deadline = {});

  // A context for Planner.Stream with the API key attached; `deadline` bounds the whole stream
  // (InfiniteDuration: none). Cancel the call with context->TryCancel() from any thread.
  std::unique_ptr<grpc::ClientContext> MakeStreamContext(
      absl::Duration deadline = absl::InfiniteDuration()) const;
  // Starts Planner.Stream on `context` (which must outlive the call). May block while the channel
  // connects; errors surface on the first Read or Write, and in Finish.
  std::unique_ptr<StreamCall> Stream(grpc::ClientContext* context);

  // Waits up to `timeout` for the channel to connect; false on timeout.
  bool WaitForConnected(absl::Duration timeout);

  const PlannerClientOptions& options() const { return options_; }
  const std::shared_ptr<grpc::Channel>& channel() const { return channel_; }

 private:
  explicit PlannerClient(const PlannerClientOptions& options) : options_(options) {}
  // A context with the API key and the deadline set.
  std::unique_ptr<grpc::ClientContext> MakeContext(absl::Duration deadline) const;

  PlannerClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Planner::Stub> planner_;
  std::unique_ptr<v1::Models::Stub> models_;
  std::unique_ptr<grpc::health::v1::Health::Stub> health_;
};

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_PLANNER_CLIENT_H_
