#include "bench/eval/calibration.h"

#include <algorithm>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "bench/eval/model_planner.h"
#include "bench/eval/stopping_rule.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"
#include "core/ops/rng.h"
#include "sim/dataset_reader.h"
#include "sim/env_registry.h"

namespace sparseplan::eval {

using nlohmann::json;

absl::StatusOr<json> CalibrateStopRule(const CalibrationOptions& f) {
  if (f.pairs < 2 || f.max_pairs < f.pairs || f.min_near < 0) {
    return absl::InvalidArgumentError(absl::StrCat("--pairs ", f.pairs, ", --max-pairs ", f.max_pairs,
                                                   ", --min-near ", f.min_near,
                                                   ": need 2 <= pairs <= max_pairs and min_near >= 0"));
  }
  if (f.settle_steps < 0) {
    return absl::InvalidArgumentError(absl::StrCat("--settle-steps: ", f.settle_steps, " must be >= 0"));
  }
  auto model = WorldModel::Load(f.model);
  if (!model.ok()) return absl::InvalidArgumentError(absl::StrCat("--model: ", model.status().message()));
  sim::DatasetReaderOptions ro;
  ro.num_hist = 3;
  ro.frameskip = (*model)->config().frameskip;
  auto reader = sim::DatasetReader::Open(f.data, ro);
  if (!reader.ok()) return absl::InvalidArgumentError(absl::StrCat("--data: ", reader.status().message()));
  sim::EnvOptions eo;
  eo.render = false;
  eo.image_size = (*model)->config().encoder.image_size;
  eo.variant = (*reader)->info().variant;  // the dataset's layout
  auto env = sim::MakeEnv(f.env, eo);
  if (!env.ok()) return env.status();
  if (auto st = (*env)->Reset(0); !st.ok()) return st.status();
  ComputePool pool(ComputePool::DefaultThreads());
  MpcOptions mpc;
  auto planner = ModelPlanner::Create(**model, mpc, f.alpha, pool);
  if (!planner.ok()) return planner.status();
  const int64_t n = (*reader)->num_windows();
  if (n < 2) return absl::InvalidArgumentError("--data: fewer than 2 windows");
  const int side = eo.image_size;
  const size_t frame_bytes = static_cast<size_t>(side) * side * 3;
  if ((*reader)->info().image_size != side) {
    return absl::InvalidArgumentError("--data: frames differ in size from the model's input");
  }
  Rng rng(f.seed);
  std::vector<double> arrived, away, away_distance;
  double farthest_arrived = 0;
  sim::Window a, b;
  const int F = (*reader)->num_frames();
  // The costs of the near misses among the pairs so far (their radius follows the farthest arrived pair).
  auto near_misses = [&] {
    std::vector<double> costs;
    for (size_t i = 0; i < away.size(); ++i) {
      if (away_distance[i] <= f.near_factor * farthest_arrived) costs.push_back(away[i]);
    }
    return costs;
  };
  int drawn = 0;
  for (int i = 0; i < f.max_pairs; ++i) {
    // Rounds of f.pairs until the near misses are enough for the false-stop quantile.
    if (i > 0 && i % f.pairs == 0 && static_cast<int>(near_misses().size()) >= f.min_near) break;
    drawn = i + 1;
    (*reader)->ReadWindow(static_cast<int64_t>(rng.UniformInt(n)), &a);
    const bool same = i % 2 == 0;
    if (!same) (*reader)->ReadWindow(static_cast<int64_t>(rng.UniformInt(n)), &b);
    const sim::Window& w2 = same ? a : b;
    const int sd = static_cast<int>(a.states.size() / F), pd = static_cast<int>(a.proprio.size() / F);
    ObservedFrame x, y;
    x.rgb.assign(a.frames.begin(), a.frames.begin() + frame_bytes);
    x.proprio.assign(a.proprio.begin(), a.proprio.begin() + pd);
    const size_t last = static_cast<size_t>(F - 1);
    y.rgb.assign(w2.frames.begin() + last * frame_bytes, w2.frames.begin() + (last + 1) * frame_bytes);
    y.proprio.assign(w2.proprio.begin() + last * pd, w2.proprio.begin() + (last + 1) * pd);
    std::vector<double> sx(a.states.begin(), a.states.begin() + sd);
    std::vector<double> sy(w2.states.begin() + last * sd, w2.states.begin() + (last + 1) * sd);
    // The goal as evaluation goals are: the same frame (velocities do not show), the state at rest, its
    // proprio accordingly (a robot is asked to arrive and stay, not to pass through at speed).
    auto goal = (*env)->RestingState(sy);
    if (!goal.ok()) return goal.status();
    const std::vector<double> goal_proprio = (*env)->Proprio();
    y.proprio.assign(goal_proprio.begin(), goal_proprio.end());
    if (absl::Status st = (*env)->SetState(sx); !st.ok()) return st;
    const double distance = (*env)->DistanceToGoal(*goal);
    bool within = (*env)->IsSuccess(*goal);
    const std::vector<double> idle((*env)->action_dim(), 0.0);
    for (int s = 0; within && s < f.settle_steps; ++s) {
      if (auto obs = (*env)->Step(idle); !obs.ok()) return obs.status();
    }
    within = within && (*env)->IsSuccess(*goal);
    auto cost = (*planner)->FrameCost(x, y);
    if (!cost.ok()) return cost.status();
    if (within) {
      arrived.push_back(*cost);
      farthest_arrived = std::max(farthest_arrived, distance);
    } else {
      away.push_back(*cost);
      away_distance.push_back(distance);
    }
  }
  const double near_distance = f.near_factor * farthest_arrived;
  const std::vector<double> near = near_misses();
  const double threshold = CalibrateStopThreshold(arrived, near.empty() ? away : near, f.max_false_stop);
  auto quantiles = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    json q = json::object();
    for (double p : {0.02, 0.1, 0.25, 0.5, 0.75, 0.9}) {
      q[absl::StrFormat("p%02.0f", 100 * p)] = v.empty() ? 0.0 : v[static_cast<size_t>(p * (v.size() - 1))];
    }
    return q;
  };
  json out = {
      {"threshold", threshold},
      {"pairs", drawn},
      {"arrived_pairs", arrived.size()},
      {"away_pairs", away.size()},
      {"arrived_cost_quantiles", quantiles(arrived)},
      {"away_cost_quantiles", quantiles(away)},
      {"near_pairs", near.size()},
      {"near_distance", near_distance},
      {"near_factor", f.near_factor},
      {"near_cost_quantiles", quantiles(near)},
      {"min_near", f.min_near},
      {"max_false_stop", f.max_false_stop},
      {"settle_steps", f.settle_steps},
      {"data", f.data},
      {"pairs_seed", f.seed},
      {"rule",
       "stop once the cost between the newest observed frame and the goal is below threshold; calibrated on "
       "training frame pairs "
       "(cost between an encoded frame and a goal made of another frame's image with its state at rest, "
       "split by "
       "the env's success test on their recorded states, still met after settle_steps idle steps); at most "
       "max_false_stop of the near misses (not arrived, within near_factor x the farthest arrived pair's "
       "distance) below it; pairs drawn in rounds of the pairs option until min_near near misses (or "
       "max_pairs)"}};
  return out;
}

}  // namespace sparseplan::eval
