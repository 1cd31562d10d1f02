#include "server/web_view_state.h"

#include <algorithm>
#include <utility>

namespace sparseplan::server {

void SessionViewState::Note(ObservationView observation) {
  latencies_ms.push_back(observation.timings.total_ms());
  while (latencies_ms.size() > kMaxLatencies) latencies_ms.pop_front();
  latest = std::move(observation);
  ++observations;
}

ObservationView ViewOfReply(const Imagined& im, const io::ModelConfig& config,
                            const v1::ActionChunkReply& reply, DecodedImage frame) {
  ObservationView v;
  v.timestep = reply.observation_timestep();
  v.frame = std::move(frame);
  v.ranked = !im.order.empty();
  if (v.ranked) {
    v.costs = im.costs;
  } else {
    v.costs = im.last_costs;
    std::sort(v.costs.begin(), v.costs.end());
    if (v.costs.size() > SessionViewState::kMaxCemCosts) v.costs.resize(SessionViewState::kMaxCemCosts);
    v.iteration_best = im.best_costs;
  }
  v.best_index = v.ranked ? im.order[0] : -1;
  v.cem_iterations = im.cem_iterations;
  v.kept_tokens = im.subset.indices;
  v.grid = config.encoder.grid();
  v.num_patches = config.num_patches();
  v.single_token = im.single_token;
  v.drop_ratio = reply.imagination().drop_ratio();
  v.chosen_by_budget = reply.imagination().chosen_by_budget();
  v.observed_cost = reply.observed_cost();
  v.timings = reply.timings();
  return v;
}

}  // namespace sparseplan::server
