// WilsonInterval: textbook values, the empty case, and bounds that stay inside [0, 1].
#include "bench/eval/wilson.h"

#include "gtest/gtest.h"

namespace sparseplan::eval {
namespace {

TEST(WilsonIntervalTest, MatchesTextbookValues) {
  // 5 of 10 at 95%: 0.2366 .. 0.7634 (Wilson 1927; Newcombe 1998, method 3).
  RateInterval half = WilsonInterval(5, 10);
  EXPECT_DOUBLE_EQ(half.rate, 0.5);
  EXPECT_NEAR(half.low, 0.2366, 1e-4);
  EXPECT_NEAR(half.high, 0.7634, 1e-4);
  // 81 of 263 (Newcombe's example): 0.2553 .. 0.3662.
  RateInterval n = WilsonInterval(81, 263);
  EXPECT_NEAR(n.low, 0.2553, 1e-4);
  EXPECT_NEAR(n.high, 0.3662, 1e-4);
}

TEST(WilsonIntervalTest, ExtremesStayInsideTheUnitInterval) {
  RateInterval none = WilsonInterval(0, 10);
  EXPECT_DOUBLE_EQ(none.low, 0.0);
  EXPECT_NEAR(none.high, 0.2775, 1e-4);
  RateInterval all = WilsonInterval(10, 10);
  EXPECT_NEAR(all.low, 0.7225, 1e-4);
  EXPECT_DOUBLE_EQ(all.high, 1.0);
}

TEST(WilsonIntervalTest, NoTrialsIsTheWholeInterval) {
  RateInterval r = WilsonInterval(0, 0);
  EXPECT_EQ(r.rate, 0.0);
  EXPECT_EQ(r.low, 0.0);
  EXPECT_EQ(r.high, 1.0);
}

TEST(WilsonIntervalTest, NarrowsWithMoreTrials) {
  const RateInterval a = WilsonInterval(5, 10), b = WilsonInterval(50, 100);
  EXPECT_LT(b.high - b.low, a.high - a.low);
  EXPECT_LT(b.low, 0.5);
  EXPECT_GT(b.high, 0.5);
}

}  // namespace
}  // namespace sparseplan::eval
