// The stop calibration on a small generated PointMaze dataset with the embedded model: pairs are split by
// the env's success test on their recorded states, and with settling only states that stay within the
// radius when left idle count as arrived (a point mass at speed coasts away), so settling can only move
// pairs from "arrived" to "away"; the threshold is set among the near misses; the JSON records its settings.
#include "bench/eval/calibration.h"

#include <unistd.h>

#include <filesystem>
#include <string>

#include "gtest/gtest.h"
#include "sim/datagen.h"

namespace sparseplan::eval {
namespace {

namespace fs = std::filesystem;

TEST(CalibrateStopRuleTest, SettlingOnlyRemovesPairsThatCoastAway) {
  const fs::path root = fs::temp_directory_path() / ("sparseplan_calibration_" + std::to_string(::getpid()));
  sim::DatagenOptions d;
  d.env = "pointmaze";
  d.out_dir = (root / "data").string();
  d.episodes = 12;
  d.steps = 40;
  d.image_size = 64;
  d.seed = 5;
  d.threads = 2;
  ASSERT_TRUE(sim::RunDatagen(d).ok());

  CalibrationOptions o;
  o.env = "pointmaze";
  o.model = std::string(SPARSEPLAN_SOURCE_DIR) + "/models/pointmaze";
  o.data = d.out_dir;
  o.pairs = 400;
  o.min_near = 0;  // one round
  o.settle_steps = 0;
  auto now = CalibrateStopRule(o);
  ASSERT_TRUE(now.ok()) << now.status();
  o.settle_steps = 125;
  auto settled = CalibrateStopRule(o);
  ASSERT_TRUE(settled.ok()) << settled.status();

  const int arrived_now = (*now)["arrived_pairs"], arrived_settled = (*settled)["arrived_pairs"];
  EXPECT_EQ(arrived_now + static_cast<int>((*now)["away_pairs"]), 400);
  EXPECT_EQ(arrived_settled + static_cast<int>((*settled)["away_pairs"]), 400);
  EXPECT_GT(arrived_now, 0) << "half the pairs are 15 steps apart in one episode: some lie within 0.5";
  EXPECT_LT(arrived_settled, arrived_now) << "random-action frames move: some must coast out when idle";
  EXPECT_EQ((*settled)["settle_steps"], 125);
  EXPECT_GE(static_cast<double>((*settled)["threshold"]), 0.0);

  // The threshold is set among near misses: not-arrived pairs within near_factor x the farthest arrived
  // pair's distance. A factor that covers the whole maze takes every not-arrived pair (the rule before).
  const int near = (*settled)["near_pairs"], away = (*settled)["away_pairs"];
  EXPECT_GT(near, 0);
  EXPECT_LE(near, away);
  EXPECT_GT(static_cast<double>((*settled)["near_distance"]), 0.0);
  EXPECT_LE(static_cast<double>((*settled)["near_distance"]), 2.0 * 0.5 + 1e-9)
      << "2 x at most the 0.5 radius";
  o.near_factor = 100;
  auto all = CalibrateStopRule(o);
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(static_cast<int>((*all)["near_pairs"]), away);
  EXPECT_EQ((*all)["arrived_pairs"], (*settled)["arrived_pairs"])
      << "the same pairs, only the near set differs";
  o.near_factor = 2;

  // Too few near misses for the false-stop quantile: more rounds of the same size, never past max_pairs.
  o.min_near = near + 1;
  o.max_pairs = 4000;
  auto more = CalibrateStopRule(o);
  ASSERT_TRUE(more.ok()) << more.status();
  const int drawn = (*more)["pairs"];
  EXPECT_GT(drawn, 400);
  EXPECT_LE(drawn, 4000);
  EXPECT_EQ(drawn % 400, 0) << "whole rounds";
  EXPECT_EQ(static_cast<int>((*more)["arrived_pairs"]) + static_cast<int>((*more)["away_pairs"]), drawn);
  EXPECT_TRUE(static_cast<int>((*more)["near_pairs"]) >= near + 1 || drawn == 4000) << *more;
  o.max_pairs = 100;
  auto few = CalibrateStopRule(o);
  ASSERT_FALSE(few.ok());
  EXPECT_NE(std::string(few.status().message()).find("--max-pairs"), std::string::npos) << few.status();
  o.max_pairs = 50000;
  o.min_near = 0;

  o.settle_steps = -1;
  auto negative = CalibrateStopRule(o);
  ASSERT_FALSE(negative.ok());
  EXPECT_NE(std::string(negative.status().message()).find("--settle-steps"), std::string::npos);
  o.settle_steps = 125;
  o.data = (root / "missing").string();
  auto bad = CalibrateStopRule(o);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(std::string(bad.status().message()).find("--data"), std::string::npos) << bad.status();
  fs::remove_all(root);
}

}  // namespace
}  // namespace sparseplan::eval
