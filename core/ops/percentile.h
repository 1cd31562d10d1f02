// Percentile: the nearest-rank percentile of a sample, the one definition every latency figure of the
// project uses: the robot's reports (client/report_json.h, sparseplan-robot), the load generator's
// summaries (loadtest/loadgen.h) and the server's live web view (server/web_view.h).
// (loadtest/latency_histogram.h keeps the same definition over histogram buckets, for runs too long to
// keep every value.) Header-only: the client library uses it without linking core/.
#ifndef SPARSEPLAN_CORE_OPS_PERCENTILE_H_
#define SPARSEPLAN_CORE_OPS_PERCENTILE_H_

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace sparseplan {

// The smallest of `values` with at least p% of them at or below it (nearest rank: the ceil(p/100 * n)-th
// smallest, the smallest for p = 0); p is clamped to [0, 100]; 0 for no values. Takes `values` by value
// (it sorts its copy).
inline double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const double rank = std::ceil(std::clamp(p, 0.0, 100.0) / 100.0 * values.size());
  const size_t i = rank < 1 ? 0 : static_cast<size_t>(rank) - 1;
  return values[std::min(i, values.size() - 1)];
}

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_OPS_PERCENTILE_H_
