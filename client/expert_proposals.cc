#include "client/expert_proposals.h"

#include <algorithm>
#include <cmath>
#include <deque>

#include "absl/strings/str_cat.h"
#include "core/ops/rng.h"
#include "sim/experts.h"
#include "sim/point_maze.h"
#include "sim/random.h"
#include "sim/wall.h"

namespace sparseplan::client {
namespace {

// Shortest path through the maze's free cells, then PD control of the point mass toward the next cell
// centre (or the goal inside its cell).
class PointMazeController final : public GoalController {
 public:
  PointMazeController(const std::vector<std::string>& layout, std::vector<double> goal)
      : layout_(layout), goal_(std::move(goal)) {
    // Breadth-first distances (in cells) to the goal's cell.
    const int rows = static_cast<int>(layout_.size());
    dist_.assign(rows, std::vector<int>(rows ? layout_[0].size() : 0, -1));
    const int gi = static_cast<int>(std::lround(goal_[0])), gj = static_cast<int>(std::lround(goal_[1]));
    if (!Free(gi, gj)) return;
    std::deque<std::pair<int, int>> open{{gi, gj}};
    dist_[gi][gj] = 0;
    while (!open.empty()) {
      auto [i, j] = open.front();
      open.pop_front();
      for (auto [di, dj] : kSteps) {
        if (Free(i + di, j + dj) && dist_[i + di][j + dj] < 0) {
          dist_[i + di][j + dj] = dist_[i][j] + 1;
          open.emplace_back(i + di, j + dj);
        }
      }
    }
  }

  std::vector<double> Act(const sim::Env& env) override {
    const std::vector<double> s = env.State();  // x, y, vx, vy
    double tx = goal_[0], ty = goal_[1];
    const int i = static_cast<int>(std::lround(s[0])), j = static_cast<int>(std::lround(s[1]));
    if (Free(i, j) && dist_[i][j] > 0) {
      for (auto [di, dj] : kSteps) {
        if (Free(i + di, j + dj) && dist_[i + di][j + dj] == dist_[i][j] - 1) {
          tx = i + di;
          ty = j + dj;
          break;
        }
      }
    }
    constexpr double kP = 4.0, kD = 0.8;
    return {std::clamp(kP * (tx - s[0]) - kD * s[2], -1.0, 1.0),
            std::clamp(kP * (ty - s[1]) - kD * s[3], -1.0, 1.0)};
  }

 private:
  static constexpr std::pair<int, int> kSteps[4] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  bool Free(int i, int j) const {
    return i >= 0 && j >= 0 && i < static_cast<int>(layout_.size()) &&
           j < static_cast<int>(layout_[i].size()) && layout_[i][j] == 'O';
  }

  const std::vector<std::string>& layout_;
  std::vector<double> goal_;
  std::vector<std::vector<int>> dist_;
};

// Wall: line up with the door in the agent's room, cross, then go to the goal.
class WallController final : public GoalController {
 public:
  explicit WallController(std::vector<double> goal) : goal_(std::move(goal)) {}

  std::vector<double> Act(const sim::Env& env) override {
    const std::vector<double> s = env.State();  // x, y, vx, vy, door
    const double door = s[4];
    const double side = s[0] < 0 ? -1.0 : 1.0, goal_side = goal_[0] < 0 ? -1.0 : 1.0;
    double tx = goal_[0], ty = goal_[1];
    if (side != goal_side) {
      tx = std::abs(s[1] - door) > 0.25 ? side * 1.0 : goal_side * 1.0;
      ty = door;
    }
    // A command of 1 moves max_speed x control_dt units per step (0.2 or 0.4 by layout): the error over
    // that reach is the command that closes it in one step.
    const auto* wall = dynamic_cast<const sim::Wall*>(&env);
    const double gain = wall != nullptr ? 1.0 / (wall->max_speed() * env.control_dt()) : 5.0;
    return {std::clamp(gain * (tx - s[0]), -1.0, 1.0), std::clamp(gain * (ty - s[1]), -1.0, 1.0)};
  }

 private:
  std::vector<double> goal_;
};

// PushT, Block Pushing: the scripted experts of sim/experts.h (noise-free; noise is added outside).
class PusherController final : public GoalController {
 public:
  explicit PusherController(std::unique_ptr<sim::Expert> expert) : expert_(std::move(expert)) {}
  std::vector<double> Act(const sim::Env& env) override { return expert_->Act(env); }

 private:
  std::unique_ptr<sim::Expert> expert_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<GoalController>> MakeGoalController(const std::string& env_name,
                                                                   const std::string& variant,
                                                                   const sim::Env& env,
                                                                   const std::vector<double>& goal_state,
                                                                   uint64_t goal_seed) {
  if (static_cast<int>(goal_state.size()) != env.state_dim()) {
    return absl::InvalidArgumentError(
        absl::StrCat("goal_state: ", goal_state.size(), " values, the env's state has ", env.state_dim()));
  }
  if (env_name == "pointmaze") {
    const std::vector<std::string>& layout = sim::PointMazeLayout(variant);
    if (layout.empty())
      return absl::InvalidArgumentError(absl::StrCat("variant: unknown pointmaze layout '", variant, "'"));
    return std::unique_ptr<GoalController>(new PointMazeController(layout, goal_state));
  }
  if (env_name == "wall") return std::unique_ptr<GoalController>(new WallController(goal_state));
  absl::StatusOr<std::unique_ptr<sim::Expert>> expert = sim::MakeExpert(env_name, {.action_noise = 0.0});
  if (!expert.ok()) return expert.status();
  (*expert)->Begin(env, goal_seed);
  return std::unique_ptr<GoalController>(new PusherController(std::move(*expert)));
}

absl::StatusOr<std::unique_ptr<ExpertProposalSource>> ExpertProposalSource::Create(
    const sim::Env& robot_env, std::unique_ptr<sim::Env> planning_env, const std::string& variant,
    const ExpertProposalOptions& options) {
  if (options.num_candidates < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("num_candidates: ", options.num_candidates, ", must be >= 1"));
  }
  if (!(options.noise >= 0.0)) return absl::InvalidArgumentError("noise: must be >= 0");
  if (planning_env == nullptr || planning_env->name() != robot_env.name()) {
    return absl::InvalidArgumentError("planning_env: must be an env of the robot's kind");
  }
  // Step needs a Reset first; every rollout then starts from SetState.
  if (absl::StatusOr<sim::Observation> obs = planning_env->Reset(0); !obs.ok()) return obs.status();
  return std::unique_ptr<ExpertProposalSource>(
      new ExpertProposalSource(robot_env, std::move(planning_env), variant, options));
}

absl::Status ExpertProposalSource::SetGoal(const std::vector<double>& goal_state, uint64_t goal_seed) {
  if (static_cast<int>(goal_state.size()) != env_->state_dim()) {
    return absl::InvalidArgumentError(
        absl::StrCat("goal_state: ", goal_state.size(), " values, the env's state has ", env_->state_dim()));
  }
  goal_ = goal_state;
  goal_seed_ = goal_seed;
  return absl::OkStatus();
}

absl::StatusOr<v1::FloatArray> ExpertProposalSource::Propose(const ProposalRequest& request) {
  if (goal_.empty()) return absl::FailedPreconditionError("proposals: SetGoal was not called");
  const int K = options_.num_candidates, T = request.chunk_length, A = env_->action_dim();
  if (T < 1 || request.action_dim != A) {
    return absl::InvalidArgumentError(absl::StrCat("proposals: chunk_length ", T, " / action_dim ",
                                                   request.action_dim, " do not fit the env (action_dim ", A,
                                                   ")"));
  }
  const std::vector<double> state = robot_env_.State();
  const sim::ActionBounds bounds = env_->action_bounds();
  v1::FloatArray out;
  out.add_shape(K);
  out.add_shape(T);
  out.add_shape(A);
  out.mutable_values()->Reserve(K * T * A);
  for (int k = 0; k < K; ++k) {
    if (absl::Status st = env_->SetState(state); !st.ok()) return st;
    absl::StatusOr<std::unique_ptr<GoalController>> controller =
        MakeGoalController(env_->name(), variant_, *env_, goal_, goal_seed_);
    if (!controller.ok()) return controller.status();
    Rng rng(sim::MixSeed(options_.seed ^ (0x9E3779B97F4A7C15ull * request.observation.timestep()), k));
    for (int i = 0; i < T; ++i) {
      std::vector<double> a = (*controller)->Act(*env_);
      for (int d = 0; d < A; ++d) {
        a[d] = std::clamp(a[d] + options_.noise * rng.Normal(), bounds.low[d], bounds.high[d]);
        out.add_values(static_cast<float>(a[d]));
      }
      if (absl::StatusOr<sim::Observation> obs = env_->Step(a); !obs.ok()) {
        env_->Reset(0).IgnoreError();  // an unstable rollout; the env must be Reset before the next one
        return obs.status();
      }
    }
  }
  return out;
}

}  // namespace sparseplan::client
