#include "server/goal_cache.h"

#include <openssl/evp.h>

#include <cstring>
#include <string_view>

namespace sparseplan::server {
namespace {

// Feeds tagged, length-prefixed fields to a SHA-256 context, so no two different goals serialize alike.
class Hasher {
 public:
  Hasher() : ctx_(EVP_MD_CTX_new()) { EVP_DigestInit_ex(ctx_, EVP_sha256(), nullptr); }
  ~Hasher() { EVP_MD_CTX_free(ctx_); }
  Hasher(const Hasher&) = delete;
  Hasher& operator=(const Hasher&) = delete;

  void Field(char tag, const void* data, uint64_t size) {
    EVP_DigestUpdate(ctx_, &tag, 1);
    EVP_DigestUpdate(ctx_, &size, sizeof(size));
    if (size > 0) EVP_DigestUpdate(ctx_, data, size);
  }
  void Bytes(char tag, std::string_view s) { Field(tag, s.data(), s.size()); }
  void Int(char tag, int64_t v) { Field(tag, &v, sizeof(v)); }
  GoalDigest Finish() {
    GoalDigest d{};
    unsigned int n = 0;
    EVP_DigestFinal_ex(ctx_, d.data(), &n);
    return d;
  }

 private:
  EVP_MD_CTX* ctx_;
};

}  // namespace

GoalDigest DigestGoal(const v1::Goal& goal) {
  Hasher h;
  const v1::Image& image = goal.image();
  h.Int('k', static_cast<int64_t>(image.pixels_case()));
  if (image.has_encoded()) {
    h.Bytes('e', image.encoded());
  } else if (image.has_raw()) {
    h.Bytes('d', image.raw().data());
    h.Int('w', image.raw().width());
    h.Int('h', image.raw().height());
    h.Int('c', image.raw().channels());
  }
  h.Field('p', goal.proprio().data(), static_cast<uint64_t>(goal.proprio_size()) * sizeof(float));
  return h.Finish();
}

namespace {

bool SameModel(const std::weak_ptr<const HostedModel>& a, const std::shared_ptr<const HostedModel>& b) {
  return !a.owner_before(b) && !b.owner_before(a) && !a.expired();
}

}  // namespace

std::shared_ptr<const EncodedGoal> GoalCache::Find(const std::string& session_id,
                                                   const std::shared_ptr<const HostedModel>& model,
                                                   const GoalDigest& digest, absl::Time now) {
  if (!enabled()) return nullptr;
  absl::MutexLock lock(&mu_);
  auto it = entries_.find(Key{session_id, model->name, model->version});
  if (it == entries_.end() || now - it->second.last_used > options_.idle_timeout) {
    if (it != entries_.end()) EraseLocked(it);
    ++counters_.misses;
    return nullptr;
  }
  Entry& e = it->second;
  if (e.digest != digest || !SameModel(e.model, model)) {
    ++counters_.misses;  // the caller re-encodes and Puts the new goal over this entry
    return nullptr;
  }
  e.last_used = now;
  lru_.splice(lru_.begin(), lru_, e.lru);
  ++counters_.hits;
  return e.goal;
}

void GoalCache::Put(const std::string& session_id, const std::shared_ptr<const HostedModel>& model,
                    const GoalDigest& digest, std::shared_ptr<const EncodedGoal> goal, absl::Time now) {
  if (!enabled()) return;
  std::shared_ptr<const EncodedGoal> replaced;  // freed outside the lock
  absl::MutexLock lock(&mu_);
  Key key{session_id, model->name, model->version};
  auto it = entries_.find(key);
  if (it == entries_.end()) {
    lru_.push_front(key);
    it = entries_.emplace(std::move(key), Entry{}).first;
    it->second.lru = lru_.begin();
  } else {
    lru_.splice(lru_.begin(), lru_, it->second.lru);
    replaced = std::move(it->second.goal);
  }
  Entry& e = it->second;
  e.digest = digest;
  e.model = model;
  e.goal = std::move(goal);
  e.last_used = now;
  while (static_cast<int>(entries_.size()) > options_.max_entries) {
    EraseLocked(entries_.find(lru_.back()));
    ++counters_.evictions;
  }
}

void GoalCache::DropModel(const std::string& name, const std::string& version) {
  absl::MutexLock lock(&mu_);
  for (auto it = entries_.begin(); it != entries_.end();) {
    const auto& [session, n, v] = it->first;
    auto next = std::next(it);
    if (n == name && (version.empty() || v == version)) EraseLocked(it);
    it = next;
  }
}

int GoalCache::SweepIdle(absl::Time now) {
  absl::MutexLock lock(&mu_);
  int dropped = 0;
  // Least recently used last: walk from the back while entries are idle.
  while (!lru_.empty()) {
    auto it = entries_.find(lru_.back());
    if (now - it->second.last_used <= options_.idle_timeout) break;
    EraseLocked(it);
    ++dropped;
  }
  return dropped;
}

GoalCache::Counters GoalCache::counters() const {
  absl::MutexLock lock(&mu_);
  Counters c = counters_;
  c.entries = static_cast<int>(entries_.size());
  return c;
}

void GoalCache::EraseLocked(std::map<Key, Entry>::iterator it) {
  lru_.erase(it->second.lru);
  entries_.erase(it);
}

}  // namespace sparseplan::server
