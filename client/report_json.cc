#include "client/report_json.h"

#include <algorithm>

#include "core/ops/percentile.h"

namespace sparseplan::client {

nlohmann::json LatencySummary(const std::vector<double>& v) {
  return {{"p50", Percentile(v, 50)},
          {"p99", Percentile(v, 99)},
          {"max", v.empty() ? 0.0 : *std::max_element(v.begin(), v.end())}};
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / v.size();
}

nlohmann::json EpisodeReportJson(const EpisodeReport& r) {
  const int64_t ranked =
      std::count_if(r.candidate_indices.begin(), r.candidate_indices.end(), [](int i) { return i >= 0; });
  nlohmann::json j = {{"session_id", r.session_id},
                      {"steps", r.steps},
                      {"seconds", r.seconds},
                      {"observations", r.observations_sent},
                      {"must_go", r.must_go_sent},
                      {"chunks", r.chunks_received},
                      {"ranked_chunks", ranked},
                      {"underruns", r.underruns},
                      {"actions_added", r.actions_added},
                      {"actions_merged", r.actions_merged},
                      {"actions_stale", r.actions_stale},
                      {"reconnects", r.reconnects},
                      {"reconnect_attempts", r.reconnect_attempts},
                      {"reply_timeouts", r.reply_timeouts},
                      {"proposals_failed", r.proposals_failed},
                      {"queued_actions_sent", r.queued_actions_sent},
                      {"tick_overruns", r.tick_overruns},
                      {"latency_ms", LatencySummary(r.latency_ms)},
                      {"server_total_ms", LatencySummary(r.server_total_ms)},
                      {"overhead_ms", LatencySummary(r.overhead_ms)},
                      {"server_queue_ms_p50", Percentile(r.server_queue_ms, 50)},
                      {"server_imagine_ms_p50", Percentile(r.server_imagine_ms, 50)},
                      {"drop_ratio", Mean(r.drop_ratios)},
                      {"stop_cost", r.stop_cost},
                      {"arrived_step", r.arrived_step}};
  if (!r.last_error.empty()) j["last_stream_error"] = r.last_error;
  if (!r.last_proposal_error.empty()) j["last_proposal_error"] = r.last_proposal_error;
  return j;
}

}  // namespace sparseplan::client
