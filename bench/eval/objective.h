// The evaluator's conversions between raw simulator values and the model's inputs; the objective on
// encoded frames itself is core's FrameCost (core/model/frame_cost.h).
#ifndef SPARSEPLAN_BENCH_EVAL_OBJECTIVE_H_
#define SPARSEPLAN_BENCH_EVAL_OBJECTIVE_H_

#include <cstdint>
#include <span>
#include <vector>

#include "core/model/frame_cost.h"
#include "core/model/world_model.h"

namespace sparseplan::eval {

// Raw simulator values <-> the model's normalized inputs, for every value of `raw` / `norm` (stacked vectors,
// dim innermost: a proprio vector, or frameskip x A actions). Sized by the span, never by a count, so that
// no caller can normalize part of a buffer.
std::vector<float> NormalizeRaw(const io::VectorInputConfig& config, std::span<const double> raw);
std::vector<double> DenormalizeToRaw(const io::VectorInputConfig& config, std::span<const float> norm);

// The proprio embedding (emb_dim) of raw proprio `raw` (proprio.dim values): normalized, then embedded.
std::vector<float> EmbedRawProprio(const WorldModel& model, std::span<const double> raw);

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_OBJECTIVE_H_
