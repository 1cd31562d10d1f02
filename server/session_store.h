// Sessions: per-robot state of a Stream (a cache, never the only copy: clients can always resend
// their goal and recent observations, on any replica).
#ifndef SPARSEPLAN_SERVER_SESSION_STORE_H_
#define SPARSEPLAN_SERVER_SESSION_STORE_H_

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "core/imagine/selectors.h"
#include "server/model_repository.h"
#include "server/request_decoder.h"

namespace sparseplan::server {

// One encoded frame: what the world model needs of an observation.
struct EncodedFrame {
  int64_t timestep = 0;
  std::vector<float> visual;         // (P, E)
  std::vector<float> proprio;        // (Pd) normalized
  std::vector<float> cls_attention;  // (P) averaged over heads
};

// A robot's session. Fields are guarded by mu; one request at a time per session.
struct Session {
  std::string id;
  std::shared_ptr<const HostedModel> model;
  DecodedSettings settings;
  int chunk_size = 0;  // raw actions per reply

  absl::Mutex mu;
  EncodedFrame goal ABSL_GUARDED_BY(mu);
  std::map<int64_t, EncodedFrame> frames ABSL_GUARDED_BY(mu);      // by timestep, pruned to the window
  std::map<int64_t, std::vector<float>> actions ABSL_GUARDED_BY(mu);  // raw (A) executed at timestep
  std::unique_ptr<TokenSelector> selector ABSL_GUARDED_BY(mu);
  std::vector<float> warm_plan ABSL_GUARDED_BY(mu);  // (H, fs*A) normalized, for warm starts
  int64_t warm_plan_timestep ABSL_GUARDED_BY(mu) = -1;
  int64_t last_timestep ABSL_GUARDED_BY(mu) = -1;
  absl::Time last_used ABSL_GUARDED_BY(mu);
};

struct SessionStoreOptions {
  absl::Duration idle_timeout = absl::Minutes(5);  // a session unused this long is freed
  int max_sessions = 4096;                          // beyond it, opening returns RESOURCE_EXHAUSTED
};

// Thread-safe.
class SessionStore {
 public:
  explicit SessionStore(const SessionStoreOptions& options) : options_(options) {}

  // Registers a new session, replacing (and so discarding the state of) any session with the same id:
  // a re-opened session starts only from what the client resends.
  absl::Status Add(std::shared_ptr<Session> session);
  // Removes `session` if it is still the registered one for its id.
  void Remove(const Session& session);
  // Frees sessions idle longer than the timeout; returns how many.
  int SweepIdle(absl::Time now);
  int size() const;

 private:
  SessionStoreOptions options_;
  mutable absl::Mutex mu_;
  std::map<std::string, std::shared_ptr<Session>> sessions_ ABSL_GUARDED_BY(mu_);
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_SESSION_STORE_H_
