#include "client/grpc_stream_transport.h"

#include <atomic>
#include <thread>

namespace sparseplan::client {

struct GrpcStreamTransport::Call {
  std::unique_ptr<grpc::ClientContext> context;
  std::unique_ptr<StreamCall> stream;  // set by the reader thread before the writer may use it

  absl::Mutex mu;
  std::deque<v1::StreamRequest> outbox ABSL_GUARDED_BY(mu);
  bool opened ABSL_GUARDED_BY(mu) = false;      // the writer may write
  bool stop ABSL_GUARDED_BY(mu) = false;        // the writer exits
  bool half_close ABSL_GUARDED_BY(mu) = false;  // the writer sends WritesDone once the outbox is empty

  std::atomic<bool> finished{false};  // both threads are done; join() will not block
  std::thread reader;
  std::thread writer;

  void Write() {
    for (;;) {
      v1::StreamRequest request;
      {
        absl::MutexLock lock(&mu);
        mu.Await(absl::Condition(
            +[](Call* c) ABSL_EXCLUSIVE_LOCKS_REQUIRED(c->mu) {
              return c->stop || (c->opened && (c->half_close || !c->outbox.empty()));
            },
            this));
        if (stop) return;
        if (outbox.empty()) break;  // half-close requested and everything written
        request = std::move(outbox.front());
        outbox.pop_front();
      }
      if (!stream->Write(request)) return;  // the call ended; the reader reports why
    }
    stream->WritesDone();
  }
};

GrpcStreamTransport::GrpcStreamTransport(PlannerClient& client, Clock& clock)
    : GrpcStreamTransport(std::vector<PlannerClient*>{&client}, clock) {}

GrpcStreamTransport::GrpcStreamTransport(std::vector<PlannerClient*> clients, Clock& clock)
    : clients_(std::move(clients)), clock_(clock) {}

GrpcStreamTransport::~GrpcStreamTransport() {
  if (current_) retired_.push_back(std::move(current_));
  for (auto& call : retired_) {
    call->context->TryCancel();
    call->reader.join();
  }
}

void GrpcStreamTransport::Push(uint64_t generation, TransportEvent event) {
  event.received = clock_.Now();
  absl::MutexLock lock(&mu_);
  if (generation != live_generation_) return;
  if (event.kind == TransportEvent::Kind::kClosed && !event.status.ok()) failed_ = true;
  events_.push_back(std::move(event));
}

void GrpcStreamTransport::Retire(bool graceful) {
  {
    absl::MutexLock lock(&mu_);
    live_generation_ = 0;
    events_.clear();
  }
  if (current_) {
    if (graceful) {
      absl::MutexLock lock(&current_->mu);
      current_->half_close = true;
    } else {
      current_->context->TryCancel();
    }
    retired_.push_back(std::move(current_));
  }
  for (auto it = retired_.begin(); it != retired_.end();) {
    if ((*it)->finished) {
      (*it)->reader.join();
      it = retired_.erase(it);
    } else {
      ++it;
    }
  }
}

void GrpcStreamTransport::Open(const v1::OpenSession& open) {
  {
    absl::MutexLock lock(&mu_);
    if (failed_) server_ = (server_ + 1) % clients_.size();  // the last call failed: the next server
    failed_ = false;
  }
  Retire(/*graceful=*/false);
  const uint64_t generation = ++generation_;
  {
    absl::MutexLock lock(&mu_);
    live_generation_ = generation;
  }
  current_ = std::make_unique<Call>();
  Call* call = current_.get();
  PlannerClient& client = *clients_[server_];
  call->context = client.MakeStreamContext();
  call->reader = std::thread([this, call, generation, open, &client] {
    call->stream = client.Stream(call->context.get());
    call->writer = std::thread([call] { call->Write(); });
    absl::Status failure;
    v1::StreamRequest request;
    *request.mutable_open() = open;
    v1::StreamResponse response;
    if (call->stream->Write(request) && call->stream->Read(&response)) {
      if (response.has_opened()) {
        TransportEvent event;
        event.kind = TransportEvent::Kind::kOpened;
        event.opened = response.opened();
        Push(generation, std::move(event));
        {
          absl::MutexLock lock(&call->mu);
          call->opened = true;
        }
        while (call->stream->Read(&response)) {
          if (!response.has_chunk()) continue;
          TransportEvent chunk;
          chunk.kind = TransportEvent::Kind::kChunk;
          chunk.chunk = std::move(*response.mutable_chunk());
          Push(generation, std::move(chunk));
        }
      } else {
        failure = absl::InternalError("Planner.Stream: the server's first message was not 'opened'");
        call->context->TryCancel();
      }
    }
    {
      absl::MutexLock lock(&call->mu);
      call->stop = true;
    }
    call->writer.join();
    const grpc::Status status = call->stream->Finish();
    TransportEvent closed;
    closed.kind = TransportEvent::Kind::kClosed;
    if (!failure.ok()) {
      closed.status = failure;
    } else if (status.ok()) {
      closed.status = absl::UnavailableError("Planner.Stream: the server ended the stream");
    } else {
      closed.status = FromGrpcStatus(status, "Planner.Stream");
    }
    Push(generation, std::move(closed));
    call->finished = true;
  });
}

void GrpcStreamTransport::Send(v1::StreamObservation observation) {
  if (!current_) return;
  v1::StreamRequest request;
  *request.mutable_observation() = std::move(observation);
  absl::MutexLock lock(&current_->mu);
  current_->outbox.push_back(std::move(request));
}

std::optional<TransportEvent> GrpcStreamTransport::Poll() {
  absl::MutexLock lock(&mu_);
  if (events_.empty()) return std::nullopt;
  TransportEvent event = std::move(events_.front());
  events_.pop_front();
  return event;
}

void GrpcStreamTransport::Close() {
  Call* call = current_.get();
  if (call == nullptr) return;
  bool opened;
  {
    absl::MutexLock lock(&call->mu);
    opened = call->opened;
  }
  Retire(/*graceful=*/opened);  // a call still waiting for its session has nothing to finish
  if (!opened) return;
  // A clean half-close lets the server finish the call with OK; a server that does not answer in time
  // is cancelled.
  for (int i = 0; i < 200 && !call->finished; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  if (!call->finished) call->context->TryCancel();
  Retire(/*graceful=*/false);
}

}  // namespace sparseplan::client
