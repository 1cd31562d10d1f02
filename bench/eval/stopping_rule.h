// StoppingRule: how a robot decides on its own that it has arrived, without the simulator's success
// signal: it stops once the model's objective between its newest observed frame and the goal (the cost at
// horizon 0: the encoder on the real camera frame and the measured proprio, no prediction) falls below a
// threshold calibrated on training data (CalibrateStopThreshold), never on evaluation episodes.
//
// Why the observed and not the plan's predicted cost: the calibration measures costs between real
// encoded frames, and that is what the observed cost is; a plan's predicted cost adds the predictor's
// optimism (CEM picks the candidate whose imagined end is best), so it falls below any real-frame
// threshold while the robot is still far away (docs/RESULTS.md "Stopping").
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
  // Whether an observed cost of `observed_cost` means "arrived". Negative (not measured by this planner)
  // and non-finite costs never stop.
  bool ShouldStop(double observed_cost) const;

 private:
  double threshold_;
};

// The stop threshold from calibration pairs of training frames: `arrived_costs` are the objective's cost
// between frames whose true states lie within the success radius of each other, `away_costs` between
// frames farther apart (the calibration passes the near misses only: CalibrateStopRule). Returns the
// largest threshold whose false-stop rate on `away_costs` is at most `max_false_stop` while it still
// accepts at least half of `arrived_costs`, or 0 (stopping disabled) when no threshold separates them
// that well. Both spans are copied and sorted internally.
double CalibrateStopThreshold(std::span<const double> arrived_costs, std::span<const double> away_costs,
                              double max_false_stop = 0.02);

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_STOPPING_RULE_H_
