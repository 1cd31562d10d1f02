// LatencyHistogram against exact nearest-rank percentiles of the same values.
#include "loadtest/latency_histogram.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "gtest/gtest.h"

namespace sparseplan::loadtest {
namespace {

double Exact(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const size_t rank = std::clamp<size_t>(static_cast<size_t>(std::ceil(p / 100.0 * v.size())), 1, v.size());
  return v[rank - 1];
}

TEST(LatencyHistogramTest, PercentilesWithinFourTenthsOfAPercentOfExact) {
  std::mt19937_64 rng(5);
  std::lognormal_distribution<double> ms(std::log(40.0), 1.2);  // 0.5 ms .. seconds
  std::vector<double> values;
  LatencyHistogram h, first, second;
  for (int i = 0; i < 100000; ++i) {
    const double v = std::round(ms(rng) * 1e3) / 1e3;  // whole microseconds, as recorded
    values.push_back(v);
    h.Record(v);
    (i % 2 ? first : second).Record(v);
  }
  first.Merge(second);
  EXPECT_EQ(h.count(), 100000);
  for (double p : {0.0, 1.0, 50.0, 90.0, 99.0, 99.9, 100.0}) {
    const double exact = Exact(values, p);
    EXPECT_NEAR(h.Percentile(p), exact, 0.004 * exact + 0.0005) << "p" << p;
    EXPECT_EQ(first.Percentile(p), h.Percentile(p)) << "p" << p;
  }
}

TEST(LatencyHistogramTest, SmallValuesAreExactAndExtremesAreClamped) {
  LatencyHistogram h;
  EXPECT_EQ(h.Percentile(50), 0.0);
  for (int us : {0, 1, 2, 255}) h.Record(us * 1e-3);
  EXPECT_DOUBLE_EQ(h.Percentile(25), 0.0);
  EXPECT_DOUBLE_EQ(h.Percentile(50), 0.001);
  EXPECT_DOUBLE_EQ(h.Percentile(75), 0.002);
  EXPECT_DOUBLE_EQ(h.Percentile(100), 0.255);
  h.Record(-5);    // negative: counted as 0
  h.Record(1e15);  // beyond 2^50 us: counted in the last bucket
  EXPECT_EQ(h.count(), 6);
  EXPECT_GT(h.Percentile(100), 1e12);
}

}  // namespace
}  // namespace sparseplan::loadtest
