// GrpcStreamTransport: a ChunkTransport over Planner.Stream. Each Open starts a new call with a reader
// thread (open, then answers) and a writer thread (observations), so the caller never blocks on the
// network; abandoned calls are cancelled and reaped in the background. With several servers (replicas
// serving the same model), an Open after a call that ended in an error goes to the next server in
// turn: a robot whose server dies re-opens its session (goal and history resent) on another.
#ifndef SPARSEPLAN_CLIENT_GRPC_STREAM_TRANSPORT_H_
#define SPARSEPLAN_CLIENT_GRPC_STREAM_TRANSPORT_H_

#include <cstdint>
#include <deque>
#include <memory>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "client/chunk_transport.h"
#include "client/clock.h"
#include "client/planner_client.h"

namespace sparseplan::client {

// Thread-compatible (one caller thread); `client` and `clock` must outlive the transport. Events are
// stamped with `clock`'s time when they arrive; the clock must be thread-safe.
class GrpcStreamTransport final : public ChunkTransport {
 public:
  GrpcStreamTransport(PlannerClient& client, Clock& clock);
  // `clients` (non-empty) in failover order; each must outlive the transport.
  GrpcStreamTransport(std::vector<PlannerClient*> clients, Clock& clock);
  // The server the next (or current) call goes to, an index into `clients`.
  size_t current_server() const { return server_; }
  ~GrpcStreamTransport() override;

  void Open(const v1::OpenSession& open) override;
  void Send(v1::StreamObservation observation) override;
  std::optional<TransportEvent> Poll() override;
  void Close() override;

 private:
  struct Call;  // one Planner.Stream call and its two threads

  // Called from a call's reader thread.
  void Push(uint64_t generation, TransportEvent event);
  // Cancels the current call (if any) and moves it to the retired list; joins retired calls that ended.
  void Retire(bool graceful);

  std::vector<PlannerClient*> clients_;
  size_t server_ = 0;
  Clock& clock_;
  std::unique_ptr<Call> current_;
  std::vector<std::unique_ptr<Call>> retired_;
  uint64_t generation_ = 0;  // of current_; only the caller thread writes it

  absl::Mutex mu_;
  uint64_t live_generation_ ABSL_GUARDED_BY(mu_) = 0;  // events of other generations are dropped
  std::deque<TransportEvent> events_ ABSL_GUARDED_BY(mu_);
  bool failed_ ABSL_GUARDED_BY(mu_) = false;  // the live call ended in an error: the next Open fails over
};

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_GRPC_STREAM_TRANSPORT_H_
