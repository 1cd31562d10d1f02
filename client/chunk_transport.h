// ChunkTransport: how the robot loop talks to a planner session, as non-blocking calls and polled
// events, so that the loop never waits on the network and tests can substitute a scripted transport.
#ifndef SPARSEPLAN_CLIENT_CHUNK_TRANSPORT_H_
#define SPARSEPLAN_CLIENT_CHUNK_TRANSPORT_H_

#include <optional>

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "sparseplan/v1/planner.pb.h"

namespace sparseplan::client {

struct TransportEvent {
  enum class Kind {
    kOpened,  // the session was opened (or re-opened): `opened` is set
    kChunk,   // an answer to an observation: `chunk` is set
    kClosed,  // the stream ended: `status` says why (never OK for a stream the server broke off)
  };
  Kind kind = Kind::kClosed;
  v1::SessionOpened opened;
  v1::ActionChunkReply chunk;
  absl::Status status;
  // When the transport received it, on the robot's clock (so latency never mixes clocks); zero when
  // the transport does not know (the loop then uses the time it polled the event).
  absl::Duration received;
};

// One session stream at a time. Implementations are used by one thread (the control loop) but may
// deliver events from their own threads internally.
class ChunkTransport {
 public:
  virtual ~ChunkTransport() = default;
  // Starts a new stream whose first message is `open`, abandoning the current one (its later events are
  // never reported). Non-blocking: the outcome is reported as kOpened or kClosed.
  virtual void Open(const v1::OpenSession& open) = 0;
  // Queues an observation on the current stream. Non-blocking; a failure is reported as kClosed.
  // REQUIRES: kOpened was reported for the current stream.
  virtual void Send(v1::StreamObservation observation) = 0;
  // The current stream's next event, if one is ready. Non-blocking.
  virtual std::optional<TransportEvent> Poll() = 0;
  // Ends the current stream (half-close, then cancel if it lingers); no further events are reported.
  // May block briefly.
  virtual void Close() = 0;
};

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_CHUNK_TRANSPORT_H_
