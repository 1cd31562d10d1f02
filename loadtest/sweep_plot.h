// The PNG of a rate sweep (sparseplan-loadgen --sweep-rates --plot): p50 and p99 latency (log scale) and
// the refused share against the offered load.
#ifndef SPARSEPLAN_LOADTEST_SWEEP_PLOT_H_
#define SPARSEPLAN_LOADTEST_SWEEP_PLOT_H_

#include <string>

#include "absl/status/status.h"
#include "nlohmann/json.hpp"

namespace sparseplan::loadtest {

// Draws `runs` (a JSON array of RunLoad summaries, in sweep order; each has open_loop_rate, latency_ms
// {p50, p99}, requests and ok) for `mode` and writes it to `path` in the format its extension names.
// Internal "--plot: cannot write <path>" when OpenCV cannot write it.
absl::Status WriteSweepPlot(const nlohmann::json& runs, const std::string& mode, const std::string& path);

}  // namespace sparseplan::loadtest

#endif  // SPARSEPLAN_LOADTEST_SWEEP_PLOT_H_
