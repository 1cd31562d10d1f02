#include "server/session_store.h"

#include "absl/strings/str_cat.h"

namespace sparseplan::server {

absl::Status SessionStore::Add(std::shared_ptr<Session> session) {
  absl::MutexLock lock(&mu_);
  if (!sessions_.count(session->id) && static_cast<int>(sessions_.size()) >= options_.max_sessions) {
    return absl::ResourceExhaustedError(
        absl::StrCat("sessions: the server already holds ", sessions_.size(), " sessions"));
  }
  sessions_[session->id] = std::move(session);
  return absl::OkStatus();
}

void SessionStore::Remove(const Session& session) {
  absl::MutexLock lock(&mu_);
  auto it = sessions_.find(session.id);
  if (it != sessions_.end() && it->second.get() == &session) sessions_.erase(it);
}

std::shared_ptr<Session> SessionStore::Find(const std::string& id) const {
  absl::MutexLock lock(&mu_);
  auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second;
}

std::vector<std::shared_ptr<Session>> SessionStore::List() const {
  absl::MutexLock lock(&mu_);
  std::vector<std::shared_ptr<Session>> out;
  out.reserve(sessions_.size());
  for (const auto& [id, session] : sessions_) out.push_back(session);
  return out;
}

int SessionStore::SweepIdle(absl::Time now) {
  std::vector<std::shared_ptr<Session>> expired;
  {
    absl::MutexLock lock(&mu_);
    for (auto it = sessions_.begin(); it != sessions_.end();) {
      Session& s = *it->second;
      bool idle = false;
      if (s.mu.TryLock()) {  // a session in use is not idle
        idle = !s.imagining && now - s.last_used > options_.idle_timeout;
        s.mu.Unlock();
      }
      if (idle) {
        expired.push_back(std::move(it->second));
        it = sessions_.erase(it);
      } else {
        ++it;
      }
    }
  }
  return static_cast<int>(expired.size());  // freed here, outside the lock
}

int SessionStore::size() const {
  absl::MutexLock lock(&mu_);
  return static_cast<int>(sessions_.size());
}

}  // namespace sparseplan::server
