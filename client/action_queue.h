// ActionQueue: the robot's queue of planned actions by timestep, and the aggregate functions that merge
// overlapping chunks (LeRobot async inference's action queue and aggregate_fn).
#ifndef SPARSEPLAN_CLIENT_ACTION_QUEUE_H_
#define SPARSEPLAN_CLIENT_ACTION_QUEUE_H_

#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace sparseplan::client {

// How a queued action and a newly received action for the same timestep combine.
enum class AggregateFn {
  kWeightedAverage,  // 0.3 old + 0.7 new (the default)
  kLatestOnly,       // new
  kAverage,          // 0.5 old + 0.5 new
  kConservative,     // 0.7 old + 0.3 new
};

// "weighted_average", "latest_only", "average", "conservative" -> the function; InvalidArgument naming
// `field` and the accepted names otherwise.
absl::StatusOr<AggregateFn> ParseAggregateFn(absl::string_view name, absl::string_view field = "aggregate");
absl::string_view AggregateFnName(AggregateFn fn);
// The merged value of one action component.
float Aggregate(AggregateFn fn, float old_value, float new_value);

// What one Merge did, in rows of the chunk.
struct MergeStats {
  int64_t added = 0;   // rows for timesteps that had no queued action
  int64_t merged = 0;  // rows combined with a queued action
  int64_t stale = 0;   // rows for timesteps already executed (dropped)
};

// Not thread-safe: the control loop owns it.
class ActionQueue {
 public:
  // REQUIRES: action_dim > 0.
  ActionQueue(int action_dim, AggregateFn fn) : action_dim_(action_dim), fn_(fn) {}

  // Merges a chunk whose row i is the action for timestep start + i; `actions` is (T, action_dim).
  // Rows before next_timestep() are stale and dropped; rows for queued timesteps are combined with the
  // queued action by the aggregate function; the others are added. Queued actions past the chunk's end
  // stay. REQUIRES: actions.size() is a multiple of action_dim.
  MergeStats Merge(int64_t start, std::span<const float> actions);

  // The action for next_timestep(), removed; nullopt when none is queued (an underrun). Either way
  // next_timestep() advances by one.
  std::optional<std::vector<float>> PopNext();

  // Queued actions (all at or after next_timestep()).
  int size() const { return static_cast<int>(queue_.size()); }
  bool empty() const { return queue_.empty(); }
  // The timestep the next PopNext executes (0 at construction).
  int64_t next_timestep() const { return next_; }
  // The queued action for `timestep`, or nullptr.
  const std::vector<float>* Find(int64_t timestep) const;
  // The queued actions for from, from + 1, ... (at most max_rows), up to the first timestep with none:
  // (n, action_dim) flattened, the head the robot executes in order (real-time chunking).
  std::vector<float> Head(int64_t from, int64_t max_rows) const;
  int action_dim() const { return action_dim_; }
  AggregateFn aggregate_fn() const { return fn_; }

 private:
  int action_dim_;
  AggregateFn fn_;
  int64_t next_ = 0;
  std::map<int64_t, std::vector<float>> queue_;  // timestep -> (action_dim)
};

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_ACTION_QUEUE_H_
