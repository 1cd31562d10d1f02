// SessionStore: the Stream sessions this server holds (server/session.h), by id, with idle expiry.
#ifndef SPARSEPLAN_SERVER_SESSION_STORE_H_
#define SPARSEPLAN_SERVER_SESSION_STORE_H_

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "server/session.h"

namespace sparseplan::server {

struct SessionStoreOptions {
  absl::Duration idle_timeout = absl::Minutes(5);  // a session unused this long is freed
  int max_sessions = 4096;                         // beyond it, opening returns RESOURCE_EXHAUSTED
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
  // The session registered as `id`, or null. The caller shares ownership: a session removed meanwhile
  // stays valid (its state is no longer updated).
  std::shared_ptr<Session> Find(const std::string& id) const;
  // Every registered session, in id order (shared as by Find). Takes only the store's lock.
  std::vector<std::shared_ptr<Session>> List() const;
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
