// LatencyHistogram: latencies counted in a log-linear histogram (the HdrHistogram layout), so that a run
// of any length keeps fixed memory and its percentiles stay exact to 0.4%.
//
// Values are microseconds, rounded: below 256 us each value has its own bucket (exact); above, every
// power of two [2^k, 2^(k+1)) is split into 128 equal buckets, so a bucket spans at most 1/128 of its
// lower bound and its midpoint is within 0.4% of any value in it. Values up to 2^50 us (35 years) fit.
// Percentile(p) is the nearest-rank percentile (the smallest recorded value with at least p% of the
// values at or below it), reported as its bucket's midpoint. Not thread-safe: one per thread, Merge().
#ifndef SPARSEPLAN_LOADTEST_LATENCY_HISTOGRAM_H_
#define SPARSEPLAN_LOADTEST_LATENCY_HISTOGRAM_H_

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>

namespace sparseplan::loadtest {

class LatencyHistogram {
 public:
  void Record(double ms) {
    const double us = std::max(0.0, ms * 1e3);
    const uint64_t v =
        us >= static_cast<double>(kMaxValue) ? kMaxValue : static_cast<uint64_t>(std::llround(us));
    ++counts_[Index(v)];
    ++count_;
  }
  void Merge(const LatencyHistogram& other) {
    for (size_t i = 0; i < counts_.size(); ++i) counts_[i] += other.counts_[i];
    count_ += other.count_;
  }
  int64_t count() const { return count_; }

  // p in [0, 100]; milliseconds; 0 when nothing was recorded.
  double Percentile(double p) const {
    if (count_ == 0) return 0;
    const int64_t rank = std::clamp<int64_t>(
        static_cast<int64_t>(std::ceil(p / 100.0 * static_cast<double>(count_))), 1, count_);
    int64_t seen = 0;
    for (size_t i = 0; i < counts_.size(); ++i) {
      seen += counts_[i];
      if (seen >= rank) return Midpoint(i) * 1e-3;
    }
    return Midpoint(counts_.size() - 1) * 1e-3;
  }

 private:
  static constexpr int kSubBits = 7;                     // 128 buckets per power of two
  static constexpr uint64_t kLinear = 2ull << kSubBits;  // values below this have their own bucket
  static constexpr int kMaxExponent = 50;
  static constexpr uint64_t kMaxValue = (1ull << kMaxExponent) - 1;
  static constexpr size_t kBuckets = kLinear + (kMaxExponent - kSubBits - 1) * (1ull << kSubBits);

  // Values >= kLinear: shift = bit_width(v) - 1 - kSubBits (>= 1), sub = v >> shift in [128, 256).
  static size_t Index(uint64_t v) {
    if (v < kLinear) return static_cast<size_t>(v);
    const int shift = std::bit_width(v) - 1 - kSubBits;
    const uint64_t sub = v >> shift;
    return static_cast<size_t>(kLinear + (shift - 1) * (1ull << kSubBits) + (sub - (1ull << kSubBits)));
  }
  static double Midpoint(size_t i) {
    if (i < kLinear) return static_cast<double>(i);
    const size_t j = i - kLinear;
    const int shift = static_cast<int>(j >> kSubBits) + 1;
    const uint64_t sub = (j & ((1ull << kSubBits) - 1)) + (1ull << kSubBits);
    return static_cast<double>(sub << shift) + static_cast<double>((1ull << shift) - 1) / 2.0;
  }

  std::array<int64_t, kBuckets> counts_{};
  int64_t count_ = 0;
};

}  // namespace sparseplan::loadtest

#endif  // SPARSEPLAN_LOADTEST_LATENCY_HISTOGRAM_H_
