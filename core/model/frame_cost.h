// FrameCost: the planning objective applied to an observed (encoded) frame instead of a predicted one:
// mean squared error of the visual tokens against the goal's over the kept subset, plus alpha x the mean
// squared error of the proprio embeddings. It is what RunRollouts scores on its predicted final frame, so
// a frame at the goal costs what a perfect prediction of it would. Used for "have I arrived?" (the
// stopping rule, the server's observed cost) and by the evaluator's diagnostic planners.
#ifndef SPARSEPLAN_CORE_MODEL_FRAME_COST_H_
#define SPARSEPLAN_CORE_MODEL_FRAME_COST_H_

#include <cstdint>
#include <span>
#include <vector>

#include "core/model/world_model.h"

namespace sparseplan {

// The proprio embedding (emb_dim) of one normalized proprio vector (proprio.dim values).
std::vector<float> EmbedNormalizedProprio(const WorldModel& model, const float* proprio);

// visual, goal_visual: (T, E); subset: kept token indices (empty: all T); proprio_emb, goal_proprio_emb:
// (emb_dim) embeddings; alpha < 0: the model's objective.alpha.
double FrameCost(const WorldModel& model, const float* visual, const float* goal_visual,
                 std::span<const int32_t> subset, const std::vector<float>& proprio_emb,
                 const std::vector<float>& goal_proprio_emb, float alpha);

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_MODEL_FRAME_COST_H_
