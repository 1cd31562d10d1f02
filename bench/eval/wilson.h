// Wilson score interval: the confidence interval of a success rate that stays inside [0, 1] and is
// honest at small n and at rates near 0 or 1 (where the normal approximation collapses to a point).
#ifndef SPARSEPLAN_BENCH_EVAL_WILSON_H_
#define SPARSEPLAN_BENCH_EVAL_WILSON_H_

namespace sparseplan::eval {

struct RateInterval {
  double rate = 0;  // successes / trials (0 when trials == 0)
  double low = 0;
  double high = 1;
};

// The Wilson interval for `successes` of `trials` at normal quantile z (1.96: 95%). trials == 0 gives
// [0, 1]. REQUIRES: 0 <= successes <= trials, z > 0.
RateInterval WilsonInterval(int successes, int trials, double z = 1.959963984540054);

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_WILSON_H_
