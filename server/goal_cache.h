// GoalCache: the encoded goals of one-shot requests (Rank, Plan) that name a session_id, so a robot
// that keeps its goal pays for encoding it once.
//
// Keyed by (session id, model name, model version). An entry holds the goal's encoding and a SHA-256
// digest of the goal's content (image encoding, bytes and size, proprio): a request reuses the tokens
// only when its goal has the same digest, and only for the very model object that encoded them (a
// reloaded version is a different model); otherwise the caller re-encodes and replaces the entry, so
// a session never gets another goal's (or another model's) tokens. Entries idle longer than the
// timeout are dropped (the Stream sessions' timeout), the least recently used entry is evicted beyond
// max_entries, and a model that stops being served takes its entries with it. Like sessions, this is
// a cache: a miss only costs an encoder call.
#ifndef SPARSEPLAN_SERVER_GOAL_CACHE_H_
#define SPARSEPLAN_SERVER_GOAL_CACHE_H_

#include <array>
#include <cstdint>
#include <list>
#include <map>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "server/model_repository.h"
#include "sparseplan/v1/types.pb.h"

namespace sparseplan::server {

struct GoalCacheOptions {
  int max_entries = 1024;                          // 0: the cache is off
  absl::Duration idle_timeout = absl::Minutes(5);  // an entry unused this long is dropped
};

using GoalDigest = std::array<uint8_t, 32>;

// SHA-256 over the goal's content, each field tagged and length-prefixed: the image's oneof case and
// its bytes (encoded) or data, width, height and channels (raw), then the proprio values.
GoalDigest DigestGoal(const v1::Goal& goal);

// What a goal's encoding is to the planner: the model's visual tokens and the normalized proprio.
struct EncodedGoal {
  std::vector<float> visual;   // (T, E)
  std::vector<float> proprio;  // (Pd)
};

// Thread-safe.
class GoalCache {
 public:
  explicit GoalCache(const GoalCacheOptions& options) : options_(options) {}

  bool enabled() const { return options_.max_entries > 0; }

  // The cached encoding of `session_id`'s goal on `model`, when the entry's digest equals `digest`,
  // it was made by this very model object and it has not expired; nullptr otherwise. Counts a hit or
  // a miss.
  std::shared_ptr<const EncodedGoal> Find(const std::string& session_id,
                                          const std::shared_ptr<const HostedModel>& model,
                                          const GoalDigest& digest, absl::Time now);
  // Stores (replacing any entry of the same key) and evicts the least recently used beyond the bound.
  void Put(const std::string& session_id, const std::shared_ptr<const HostedModel>& model,
           const GoalDigest& digest, std::shared_ptr<const EncodedGoal> goal, absl::Time now);
  // Drops the entries of a model version ("" = every version of the name).
  void DropModel(const std::string& name, const std::string& version);
  // Drops entries idle longer than the timeout; returns how many.
  int SweepIdle(absl::Time now);

  struct Counters {
    int64_t hits = 0, misses = 0, evictions = 0;
    int entries = 0;
  };
  Counters counters() const;

 private:
  using Key = std::tuple<std::string, std::string, std::string>;  // session id, model name, version
  struct Entry {
    GoalDigest digest;
    std::weak_ptr<const HostedModel> model;  // identity of the encoder (owner comparison)
    std::shared_ptr<const EncodedGoal> goal;
    absl::Time last_used;
    std::list<Key>::iterator lru;  // position in lru_ (front: most recent)
  };
  void EraseLocked(std::map<Key, Entry>::iterator it) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const GoalCacheOptions options_;
  mutable absl::Mutex mu_;
  std::map<Key, Entry> entries_ ABSL_GUARDED_BY(mu_);
  std::list<Key> lru_ ABSL_GUARDED_BY(mu_);
  Counters counters_ ABSL_GUARDED_BY(mu_);
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_GOAL_CACHE_H_
