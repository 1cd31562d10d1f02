// Stop-threshold calibration: derives the stopping rule's threshold for a model from its training data
// (never from evaluation episodes), as the JSON that `sparseplan-eval calibrate` writes to MODEL/stop.json.
#ifndef SPARSEPLAN_BENCH_EVAL_CALIBRATION_H_
#define SPARSEPLAN_BENCH_EVAL_CALIBRATION_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "nlohmann/json.hpp"

namespace sparseplan::eval {

struct CalibrationOptions {
  std::string env = "pointmaze";
  std::string model;      // bundle folder
  std::string data;       // training dataset folder (sparseplan-datagen)
  int pairs = 2000;       // pairs per round: rounds are drawn until min_near near misses or max_pairs
  int min_near = 100;     // near misses the false-stop quantile needs (0: one round)
  int max_pairs = 50000;  // the most pairs drawn
  uint64_t seed = 7;
  float alpha = -1.0f;  // proprio weight; < 0: the model's
  // Allowed fraction of near-miss pairs (not arrived, but within near_factor x the farthest arrived pair's
  // distance) whose cost falls below the threshold: where a robot decides whether to stop, it is near
  // the goal, so the false stops that matter are those of near misses, not of far pairs (which would let
  // the threshold loosen in proportion to how many easy far pairs the sample holds).
  double max_false_stop = 0.02;
  double near_factor = 2.0;
  // A pair counts as "arrived" only if the first frame's state, left to the physics with zero actions
  // for this many env steps, is still within the success radius: a robot that stops acting must stay
  // there (a point mass at speed coasts away). 0: within the radius now is enough.
  int settle_steps = 125;
};

// Scores pairs of training frames with the model's objective (rounds of options.pairs, until
// options.min_near near misses or options.max_pairs): half 15 env steps apart in one episode
// (often within the success radius), half from two random windows (mostly far apart), split by the env's
// own success test on their recorded states (after settle_steps idle steps); then CalibrateStopThreshold
// over the arrived pairs and the near misses (all pairs not arrived when there are none). Returns
// {"threshold", pair counts, cost quantiles of the sets, the settings}. Errors name the option ("--data:
// ...").
absl::StatusOr<nlohmann::json> CalibrateStopRule(const CalibrationOptions& options);

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_CALIBRATION_H_
