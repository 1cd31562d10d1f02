// Percentile: the nearest-rank percentile of a sample, the one definition the robot's reports
// (client/report_json.h, sparseplan-robot) and the load generator's summaries (loadtest/loadgen.h) use.
// (loadtest/latency_histogram.h keeps the same definition over histogram buckets, for runs too long to
// keep every value.)
#ifndef SPARSEPLAN_CLIENT_PERCENTILE_H_
#define SPARSEPLAN_CLIENT_PERCENTILE_H_

#include <vector>

namespace sparseplan::client {

// The smallest of `values` with at least p% of them at or below it (nearest rank: the ceil(p/100 * n)-th
// smallest, the smallest for p = 0); p is clamped to [0, 100]; 0 for no values. Takes `values` by value
// (it sorts its copy).
double Percentile(std::vector<double> values, double p);

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_PERCENTILE_H_
