#include "sim/experts.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "sim/block_push.h"
#include "sim/push_t.h"
#include "sim/pusher_env.h"
#include "sim/random.h"

namespace sparseplan::sim {
namespace {

PlanarObject TBlock(double x, double y, double angle) {
  return PlanarObject{{{0, -0.257, 0.6, 0.15}, {0, 0.343, 0.15, 0.45}}, {x, y, angle}};
}

PlanarObject Cube(double x, double y, double angle) {
  const double h = BlockPush::kBlockHalf;
  return PlanarObject{{{0, 0, h, h}}, {x, y, angle}};
}

// PushT: push the T to its goal pose, then park the pusher at its goal position.
class PushTExpert : public Expert {
 public:
  explicit PushTExpert(const ExpertOptions& options)
      : Expert(options, PlanarPushPlanner::Options{.rotation_weight = 0.5}) {}

 private:
  void ResetController() override { parking_ = false; }

  void Target(const std::vector<double>& s, double* tx, double* ty) override {
    const std::vector<double>& g = goal();
    const PlanarObject block = TBlock(s[2], s[3], s[4]);
    const double position_error = std::hypot(g[2] - s[2], g[3] - s[3]);
    const double angle_error = std::abs(WrapAngle(g[4] - s[4]));
    // Hysteresis between pushing and parking so that small disturbances do not cause chattering.
    if (parking_ ? (position_error > 0.14 || angle_error > 0.22)
                 : (position_error < 0.07 && angle_error < 0.1)) {
      parking_ = !parking_;
      planner().Reset();
    }
    if (parking_) {
      planner().MoveTarget(s[0], s[1], g[0], g[1], {block}, tx, ty);
    } else {
      planner().PushTarget(s[0], s[1], block, Pose2{g[2], g[3], g[4]}, {}, tx, ty);
    }
  }

  bool parking_ = false;
};

// Block Pushing: push block 1 into target 1, then block 2 into target 2 (and back to any block that
// was knocked out), the other block being an obstacle.
class BlockPushExpert : public Expert {
 public:
  explicit BlockPushExpert(const ExpertOptions& options)
      : Expert(options, PlanarPushPlanner::Options{.rotation_weight = 0.0}) {}

 private:
  void ResetController() override { current_ = -1; }

  void Target(const std::vector<double>& s, double* tx, double* ty) override {
    const std::vector<double>& g = goal();
    const PlanarObject blocks[2] = {Cube(s[2], s[3], s[4]), Cube(s[5], s[6], s[7])};
    const double goals[2][2] = {{g[2], g[3]}, {g[5], g[6]}};
    double errors[2];
    for (int i = 0; i < 2; ++i)
      errors[i] = std::hypot(goals[i][0] - blocks[i].pose.x, goals[i][1] - blocks[i].pose.y);
    // Work on a block until it is well inside its target; pick up any block that is out.
    if (current_ < 0 || errors[current_] < 0.06) {
      const int next = errors[0] >= 0.12 ? 0 : (errors[1] >= 0.12 ? 1 : -1);
      if (next != current_) planner().Reset();
      current_ = next;
    }
    if (current_ < 0) {  // both done: stay clear of the blocks
      *tx = s[0];
      *ty = s[1];
      return;
    }
    const int other = 1 - current_;
    planner().PushTarget(s[0], s[1], blocks[current_], Pose2{goals[current_][0], goals[current_][1], 0},
                         {blocks[other]}, tx, ty);
  }

  int current_ = -1;
};

}  // namespace

Expert::Expert(const ExpertOptions& options, const PlanarPushPlanner::Options& planner)
    : options_(options), planner_(planner) {}

void Expert::Begin(const Env& env, uint64_t seed) {
  goal_ = env.SampleGoalState(MixSeed(seed, 0));
  rng_ = Rng(MixSeed(seed, 1));
  planner_.Reset();
  ResetController();
}

std::vector<double> Expert::Act(const Env& env) {
  const std::vector<double> s = env.State();
  double tx, ty;
  Target(s, &tx, &ty);
  double dx = tx - s[0], dy = ty - s[1];
  if (const double norm = std::hypot(dx, dy); norm > options_.max_step) {
    dx *= options_.max_step / norm;
    dy *= options_.max_step / norm;
  }
  std::vector<double> action = {dx / PusherEnv::kActionScale, dy / PusherEnv::kActionScale};
  const double noise = options_.action_noise;
  for (double& a : action) a = std::clamp(a + (noise > 0 ? noise * rng_.Normal() : 0.0), -1.0, 1.0);
  return action;
}

absl::StatusOr<std::unique_ptr<Expert>> MakeExpert(const std::string& env_name,
                                                   const ExpertOptions& options) {
  if (!(options.action_noise >= 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("expert action_noise: ", options.action_noise, ", must be >= 0"));
  }
  if (!(options.max_step > 0)) {
    return absl::InvalidArgumentError(absl::StrCat("expert max_step: ", options.max_step, ", must be > 0"));
  }
  if (env_name == "pusht") return std::unique_ptr<Expert>(new PushTExpert(options));
  if (env_name == "blockpush") return std::unique_ptr<Expert>(new BlockPushExpert(options));
  return absl::InvalidArgumentError(absl::StrCat("env '", env_name, "' has no scripted expert"));
}

}  // namespace sparseplan::sim
