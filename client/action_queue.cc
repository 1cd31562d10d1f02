#include "client/action_queue.h"

#include <cassert>

#include "absl/strings/str_cat.h"

namespace sparseplan::client {

absl::StatusOr<AggregateFn> ParseAggregateFn(absl::string_view name, absl::string_view field) {
  if (name == "weighted_average") return AggregateFn::kWeightedAverage;
  if (name == "latest_only") return AggregateFn::kLatestOnly;
  if (name == "average") return AggregateFn::kAverage;
  if (name == "conservative") return AggregateFn::kConservative;
  return absl::InvalidArgumentError(
      absl::StrCat(field, ": unknown aggregate function '", name,
                   "' (expected weighted_average, latest_only, average or conservative)"));
}

absl::string_view AggregateFnName(AggregateFn fn) {
  switch (fn) {
    case AggregateFn::kWeightedAverage:
      return "weighted_average";
    case AggregateFn::kLatestOnly:
      return "latest_only";
    case AggregateFn::kAverage:
      return "average";
    case AggregateFn::kConservative:
      return "conservative";
  }
  return "?";
}

float Aggregate(AggregateFn fn, float old_value, float new_value) {
  switch (fn) {
    case AggregateFn::kWeightedAverage:
      return 0.3f * old_value + 0.7f * new_value;
    case AggregateFn::kLatestOnly:
      return new_value;
    case AggregateFn::kAverage:
      return 0.5f * old_value + 0.5f * new_value;
    case AggregateFn::kConservative:
      return 0.7f * old_value + 0.3f * new_value;
  }
  return new_value;
}

MergeStats ActionQueue::Merge(int64_t start, std::span<const float> actions) {
  assert(actions.size() % action_dim_ == 0);
  MergeStats stats;
  const int64_t rows = static_cast<int64_t>(actions.size()) / action_dim_;
  for (int64_t i = 0; i < rows; ++i) {
    const int64_t t = start + i;
    const std::span<const float> row = actions.subspan(i * action_dim_, action_dim_);
    if (t < next_) {
      ++stats.stale;
      continue;
    }
    auto [it, inserted] = queue_.try_emplace(t, row.begin(), row.end());
    if (inserted) {
      ++stats.added;
      continue;
    }
    for (int a = 0; a < action_dim_; ++a) it->second[a] = Aggregate(fn_, it->second[a], row[a]);
    ++stats.merged;
  }
  return stats;
}

std::optional<std::vector<float>> ActionQueue::PopNext() {
  std::optional<std::vector<float>> out;
  auto it = queue_.find(next_);
  if (it != queue_.end()) {
    out = std::move(it->second);
    queue_.erase(it);
  }
  ++next_;
  return out;
}

const std::vector<float>* ActionQueue::Find(int64_t timestep) const {
  auto it = queue_.find(timestep);
  return it == queue_.end() ? nullptr : &it->second;
}

std::vector<float> ActionQueue::Head(int64_t from, int64_t max_rows) const {
  std::vector<float> out;
  for (auto it = queue_.find(from); it != queue_.end() && it->first == from && max_rows > 0;
       ++it, ++from, --max_rows) {
    out.insert(out.end(), it->second.begin(), it->second.end());
  }
  return out;
}

}  // namespace sparseplan::client
