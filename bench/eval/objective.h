// The model's planning objective on encoded frames (what RunRollouts computes on predicted ones): the mean
// squared error of the visual tokens over the kept subset plus alpha x the mean squared error of the
// proprio embedding. Shared by the stopping-rule calibration and the sim-latent diagnostic planner.
#ifndef SPARSEPLAN_BENCH_EVAL_OBJECTIVE_H_
#define SPARSEPLAN_BENCH_EVAL_OBJECTIVE_H_

#include <cstdint>
#include <span>
#include <vector>

#include "core/model/world_model.h"

namespace sparseplan::eval {

// The proprio embedding (emb_dim) of raw proprio `raw` (proprio.dim values): normalized, then embedded.
std::vector<float> EmbedRawProprio(const WorldModel& model, std::span<const double> raw);

// visual, goal_visual: (T, E); subset: kept token indices (empty: all T); proprio_emb, goal_proprio_emb:
// (emb_dim); alpha < 0: the model's.
double ObjectiveCost(const WorldModel& model, const float* visual, const float* goal_visual,
                     std::span<const int32_t> subset, const std::vector<float>& proprio_emb,
                     const std::vector<float>& goal_proprio_emb, float alpha);

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_OBJECTIVE_H_
