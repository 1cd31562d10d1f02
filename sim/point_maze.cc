#include "sim/point_maze.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"

namespace sparseplan::sim {
namespace {

constexpr double kMaxSpeed = 5.0;     // D4RL clips qvel to this before each action
constexpr double kResetNoise = 0.1;   // uniform position noise around a cell centre at reset, as D4RL
constexpr double kResetVelStd = 0.1;  // normal velocity noise at reset, as D4RL
constexpr double kGoalNoise = 0.35;   // goals anywhere in a free cell that the agent (r 0.1) fits in

}  // namespace

const std::vector<std::string>& PointMazeLayout(const std::string& variant) {
  static const std::vector<std::string> kUMaze = {"#####", "#OOO#", "###O#", "#OOO#", "#####"};
  static const std::vector<std::string> kMedium = {"########", "#OO##OO#", "#OO#OOO#", "##OOO###",
                                                   "#OO#OOO#", "#O#OO#O#", "#OOO#OO#", "########"};
  static const std::vector<std::string> kNone;
  if (variant.empty() || variant == "umaze") return kUMaze;
  if (variant == "medium") return kMedium;
  return kNone;
}

absl::StatusOr<std::unique_ptr<PointMaze>> PointMaze::Create(const EnvOptions& options) {
  const std::vector<std::string>& layout = PointMazeLayout(options.variant);
  if (layout.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("pointmaze: unknown variant '", options.variant, "' (expected umaze or medium)"));
  }
  const std::string variant = options.variant.empty() ? "umaze" : options.variant;
  absl::StatusOr<ModelPtr> model = LoadEnvModel(options, "point_maze_" + variant + ".xml");
  if (!model.ok()) return model.status();
  if ((*model)->nq != 2 || (*model)->nv != 2 || (*model)->nu != 2) {
    return absl::InvalidArgumentError("pointmaze: the model must have 2 slide joints and 2 motors");
  }
  absl::StatusOr<DataPtr> data = MakeData(model->get());
  if (!data.ok()) return data.status();
  std::vector<std::pair<double, double>> free;
  for (size_t i = 0; i < layout.size(); ++i) {
    for (size_t j = 0; j < layout[i].size(); ++j) {
      if (layout[i][j] == 'O') free.emplace_back(static_cast<double>(i), static_cast<double>(j));
    }
  }
  return std::unique_ptr<PointMaze>(
      new PointMaze(options, *std::move(model), *std::move(data), std::move(free)));
}

PointMaze::PointMaze(const EnvOptions& options, ModelPtr model, DataPtr data,
                     std::vector<std::pair<double, double>> free)
    : MujocoEnv("pointmaze", options, std::move(model), std::move(data), /*frame_skip=*/5,
                ActionBounds{{-1.0, -1.0}, {1.0, 1.0}}),
      free_cells_(std::move(free)) {}

absl::Status PointMaze::ResetEpisode(SimRandom& rng) {
  mjData* d = mutable_data();
  const auto& cell = free_cells_[rng.UniformInt(free_cells_.size())];
  d->qpos[0] = cell.first + rng.Uniform(-kResetNoise, kResetNoise);
  d->qpos[1] = cell.second + rng.Uniform(-kResetNoise, kResetNoise);
  d->qvel[0] = kResetVelStd * rng.Normal();
  d->qvel[1] = kResetVelStd * rng.Normal();
  return absl::OkStatus();
}

absl::Status PointMaze::Advance(std::span<const double> action) {
  mjData* d = mutable_data();
  for (int i = 0; i < 2; ++i) d->qvel[i] = std::clamp(d->qvel[i], -kMaxSpeed, kMaxSpeed);
  return MujocoEnv::Advance(action);
}

std::vector<double> PointMaze::State() const {
  const mjData* d = data();
  return {d->qpos[0], d->qpos[1], d->qvel[0], d->qvel[1]};
}

absl::Status PointMaze::SetState(std::span<const double> state) {
  if (absl::Status s = CheckStateSize(state); !s.ok()) return s;
  mjData* d = mutable_data();
  d->qpos[0] = state[0];
  d->qpos[1] = state[1];
  d->qvel[0] = state[2];
  d->qvel[1] = state[3];
  return AfterStateChange();
}

std::vector<double> PointMaze::SampleGoalState(uint64_t seed) const {
  SimRandom rng(seed);
  const auto& cell = free_cells_[rng.UniformInt(free_cells_.size())];
  return {cell.first + rng.Uniform(-kGoalNoise, kGoalNoise),
          cell.second + rng.Uniform(-kGoalNoise, kGoalNoise), 0.0, 0.0};
}

double PointMaze::DistanceToGoal(std::span<const double> goal) const {
  const mjData* d = data();
  return std::hypot(d->qpos[0] - goal[0], d->qpos[1] - goal[1]);
}

bool PointMaze::IsSuccess(std::span<const double> goal) const {
  return DistanceToGoal(goal) < kSuccessRadius;
}

}  // namespace sparseplan::sim
