#include "bench/eval/stopping_rule.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace sparseplan::eval {

bool StoppingRule::ShouldStop(double observed_cost) const {
  return enabled() && std::isfinite(observed_cost) && observed_cost >= 0 && observed_cost < threshold_;
}

double CalibrateStopThreshold(std::span<const double> arrived_costs, std::span<const double> away_costs,
                              double max_false_stop) {
  if (arrived_costs.empty() || away_costs.empty()) return 0;
  std::vector<double> away(away_costs.begin(), away_costs.end());
  std::vector<double> arrived(arrived_costs.begin(), arrived_costs.end());
  std::sort(away.begin(), away.end());
  std::sort(arrived.begin(), arrived.end());
  // The largest threshold t with #{away < t} <= max_false_stop * |away|: the k-th smallest away cost,
  // k = floor(max_false_stop * |away|) (costs below it are the allowed false stops).
  const size_t k = static_cast<size_t>(std::floor(max_false_stop * static_cast<double>(away.size())));
  const double threshold = away[std::min(k, away.size() - 1)];
  const size_t accepted =
      static_cast<size_t>(std::lower_bound(arrived.begin(), arrived.end(), threshold) - arrived.begin());
  if (2 * accepted < arrived.size()) return 0;
  return threshold;
}

}  // namespace sparseplan::eval
