// StoppingRule and its calibration: stops only below the threshold, never on non-finite costs, never
// when disabled; calibration keeps false stops within the allowed rate and refuses to separate costs that
// do not separate.
#include "bench/eval/stopping_rule.h"

#include <cmath>
#include <limits>
#include <vector>

#include "gtest/gtest.h"

namespace sparseplan::eval {
namespace {

TEST(StoppingRuleTest, StopsOnlyBelowTheThreshold) {
  StoppingRule rule(0.5);
  EXPECT_TRUE(rule.enabled());
  EXPECT_TRUE(rule.ShouldStop(0.49));
  EXPECT_FALSE(rule.ShouldStop(0.5));
  EXPECT_FALSE(rule.ShouldStop(3.0));
  EXPECT_FALSE(rule.ShouldStop(std::numeric_limits<double>::quiet_NaN()));
  EXPECT_FALSE(rule.ShouldStop(-std::numeric_limits<double>::infinity()));
  EXPECT_FALSE(rule.ShouldStop(-1.0));  // a planner without a learned objective measures no cost
}

TEST(StoppingRuleTest, DisabledNeverStops) {
  StoppingRule off;
  EXPECT_FALSE(off.enabled());
  EXPECT_FALSE(off.ShouldStop(0.0));
  EXPECT_FALSE(off.ShouldStop(-1.0));
}

TEST(CalibrateStopThresholdTest, SeparatesSeparableCosts) {
  std::vector<double> arrived, away;
  for (int i = 0; i < 100; ++i) arrived.push_back(0.01 * i);     // 0 .. 0.99
  for (int i = 0; i < 100; ++i) away.push_back(2.0 + 0.01 * i);  // 2 .. 2.99
  const double t = CalibrateStopThreshold(arrived, away, 0.02);
  // The third-smallest away cost: at most 2 of 100 far pairs (2%) fall below it.
  EXPECT_DOUBLE_EQ(t, 2.02);
  int false_stops = 0;
  for (double a : away) false_stops += StoppingRule(t).ShouldStop(a);
  EXPECT_LE(false_stops, 2);
  for (double a : arrived) EXPECT_TRUE(StoppingRule(t).ShouldStop(a));
}

TEST(CalibrateStopThresholdTest, RefusesWhenCostsDoNotSeparate) {
  std::vector<double> arrived, away;
  for (int i = 0; i < 100; ++i) arrived.push_back(1.0 + 0.01 * i);
  for (int i = 0; i < 100; ++i) away.push_back(0.5 + 0.01 * i);  // far pairs look closer than near ones
  EXPECT_EQ(CalibrateStopThreshold(arrived, away, 0.02), 0.0);
}

TEST(CalibrateStopThresholdTest, EmptyInputsDisableStopping) {
  std::vector<double> some = {1.0, 2.0};
  EXPECT_EQ(CalibrateStopThreshold({}, some), 0.0);
  EXPECT_EQ(CalibrateStopThreshold(some, {}), 0.0);
}

}  // namespace
}  // namespace sparseplan::eval
