#include "client/async_robot_options.h"

#include "absl/strings/str_cat.h"

namespace sparseplan::client {

absl::Status ValidateAsyncRobotOptions(const AsyncRobotOptions& o) {
  if (o.action_dim < 1) return absl::InvalidArgumentError("action_dim: must be >= 1");
  if (!(o.latency_budget_fraction >= 0.0 && o.latency_budget_fraction <= 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("latency_budget_fraction: ", o.latency_budget_fraction, " outside [0, 1]"));
  }
  if (!(o.chunk_size_threshold >= 0.0 && o.chunk_size_threshold <= 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("chunk_size_threshold: ", o.chunk_size_threshold, " outside [0, 1]"));
  }
  if (o.control_period <= absl::ZeroDuration())
    return absl::InvalidArgumentError("control_period: must be > 0");
  if (o.chunk_size < 0) return absl::InvalidArgumentError("chunk_size: must be >= 0");
  if (!o.safe_action.empty() && static_cast<int>(o.safe_action.size()) != o.action_dim) {
    return absl::InvalidArgumentError(
        absl::StrCat("safe_action: ", o.safe_action.size(), " values, action_dim is ", o.action_dim));
  }
  if (o.action_low.size() != o.action_high.size() ||
      (!o.action_low.empty() && static_cast<int>(o.action_low.size()) != o.action_dim)) {
    return absl::InvalidArgumentError("action_low, action_high: both empty or both action_dim values");
  }
  if (o.proposal_chunk_length < 0) return absl::InvalidArgumentError("proposal_chunk_length: must be >= 0");
  if (o.reply_timeout <= absl::ZeroDuration())
    return absl::InvalidArgumentError("reply_timeout: must be > 0");
  if (o.reconnect_initial_backoff <= absl::ZeroDuration() ||
      o.reconnect_max_backoff < o.reconnect_initial_backoff) {
    return absl::InvalidArgumentError(
        "reconnect_initial_backoff, reconnect_max_backoff: need 0 < initial <= max");
  }
  if (o.reconnect_timeout <= absl::ZeroDuration())
    return absl::InvalidArgumentError("reconnect_timeout: must be > 0");
  return absl::OkStatus();
}

}  // namespace sparseplan::client
