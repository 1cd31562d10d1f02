// EpisodeReport as JSON (sparseplan-robot's --json output), and the summaries it uses.
#ifndef SPARSEPLAN_CLIENT_REPORT_JSON_H_
#define SPARSEPLAN_CLIENT_REPORT_JSON_H_

#include <vector>

#include "client/async_robot.h"
#include "nlohmann/json.hpp"

namespace sparseplan::client {

// {"p50", "p99", "max"} of `values` (zeros when empty).
nlohmann::json LatencySummary(const std::vector<double>& values);
// The mean of `values`; 0 when empty.
double Mean(const std::vector<double>& values);
// Every counter of `report`, latency summaries (ms) and the mean drop ratio. The caller adds what only it
// knows (episode index, success, distance).
nlohmann::json EpisodeReportJson(const EpisodeReport& report);

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_REPORT_JSON_H_
