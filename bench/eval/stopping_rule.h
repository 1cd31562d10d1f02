// StoppingRule: how a robot decides on its own that it has arrived, without the simulator's success
// signal: it stops once the planner's predicted cost of its plan falls below a threshold that was
// calibrated on training data (CalibrateStopThreshold), never on evaluation episodes.
#ifndef SPARSEPLAN_BENCH_EVAL_STOPPING_RULE_H_
#define SPARSEPLAN_BENCH_EVAL_STOPPING_RULE_H_

#include <span>

namespace sparseplan::eval {

class StoppingRule {
 public:
  // threshold <= 0 disables stopping (the robot acts for the whole budget).
  explicit StoppingRule(double threshold = 0) : threshold_(threshold) {}

  bool enabled() const { return threshold_ > 0; }
  double threshold() const { return threshold_; }
  // Whether a plan whose predicted cost is `predicted_cost` means "arrived". Non-finite costs never stop.
  bool ShouldStop(double predicted_cost) const;

 private:
  double threshold_;
};

// The stop threshold from calibration pairs of training frames: `arrived_costs` are the objective's cost
// between frames whose true states lie within the success radius of each other, `away_costs` between
// frames farther apart. Returns the largest threshold whose false-stop rate on `away_costs` is at most
// `max_false_stop` while it still accepts at least half of `arrived_costs`, or 0 (stopping disabled) when
// no threshold separates them that well. Both spans are copied and sorted internally.
double CalibrateStopThreshold(std::span<const double> arrived_costs, std::span<const double> away_costs,
                              double max_false_stop = 0.02);

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_STOPPING_RULE_H_
