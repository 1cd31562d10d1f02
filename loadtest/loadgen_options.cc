#include "loadtest/loadgen_options.h"

namespace sparseplan::loadtest {

absl::Status ValidateLoadgenOptions(const LoadgenOptions& o) {
  if (!o.plot.empty() && o.sweep_rates.empty())
    return absl::InvalidArgumentError("--plot needs --sweep-rates");
  if (!o.sweep_rates.empty() && o.mode == "stream") {
    return absl::InvalidArgumentError("--sweep-rates: stream mode is closed loop only");
  }
  if (o.period_ms > 0 && (o.rate > 0 || !o.sweep_rates.empty())) {
    return absl::InvalidArgumentError(
        "--period-ms paces the closed loop; it does not go with --rate or --sweep-rates");
  }
  if (o.mode == "stream" && o.rate > 0) {
    return absl::InvalidArgumentError(
        "--rate: stream mode is closed loop only (each robot waits for its answer)");
  }
  return absl::OkStatus();
}

}  // namespace sparseplan::loadtest
