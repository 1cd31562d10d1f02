#include "bench/eval/wilson.h"

#include <algorithm>
#include <cmath>

namespace sparseplan::eval {

RateInterval WilsonInterval(int successes, int trials, double z) {
  RateInterval r;
  if (trials <= 0) return r;
  const double n = trials, p = static_cast<double>(successes) / n, z2 = z * z;
  const double centre = (p + z2 / (2 * n)) / (1 + z2 / n);
  const double half = z / (1 + z2 / n) * std::sqrt(p * (1 - p) / n + z2 / (4 * n * n));
  r.rate = p;
  r.low = std::max(0.0, centre - half);
  r.high = std::min(1.0, centre + half);
  return r;
}

}  // namespace sparseplan::eval
