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
      new PointMaze(options, *std::move(model), *std::move(data), std::move(free), layout));
}

PointMaze::PointMaze(const EnvOptions& options, ModelPtr model, DataPtr data,
                     std::vector<std::pair<double, double>> free, std::vector<std::string> layout)
    : MujocoEnv("pointmaze", options, std::move(model), std::move(data), /*frame_skip=*/5,
                ActionBounds{{-1.0, -1.0}, {1.0, 1.0}}),
      free_cells_(std::move(free)),
      layout_(std::move(layout)) {}

bool PointMaze::IsFreePosition(double x, double y) const {
  // Wall cell (i, j) covers [i - 0.5, i + 0.5] x [j - 0.5, j + 0.5]; the point must lie outside every wall
  // cell grown by the margin (outside the layout counts as wall). Only cells around the point can be near.
  const double reach = 0.5 + kFreeMargin;
  for (int i = static_cast<int>(std::floor(x - reach)); i <= static_cast<int>(std::ceil(x + reach)); ++i) {
    for (int j = static_cast<int>(std::floor(y - reach)); j <= static_cast<int>(std::ceil(y + reach)); ++j) {
      const bool wall = i < 0 || j < 0 || i >= static_cast<int>(layout_.size()) ||
                        j >= static_cast<int>(layout_[i].size()) || layout_[i][j] != 'O';
      if (wall && std::abs(x - i) < reach && std::abs(y - j) < reach) return false;
    }
  }
  return true;
}

std::pair<double, double> PointMaze::SampleFreePosition(Rng& rng) const {
  // Rejection sampling from the free cells' bounding box less the margin (the reference's
  // rs.uniform(0.5, 3.1) square for the U-maze, in its coordinates).
  double lo_x = 1e9, hi_x = -1e9, lo_y = 1e9, hi_y = -1e9;
  for (const auto& [i, j] : free_cells_) {
    lo_x = std::min(lo_x, i);
    hi_x = std::max(hi_x, i);
    lo_y = std::min(lo_y, j);
    hi_y = std::max(hi_y, j);
  }
  const double in = 0.5 - kFreeMargin;
  for (;;) {
    const double x = rng.Uniform(lo_x - in, hi_x + in), y = rng.Uniform(lo_y - in, hi_y + in);
    if (IsFreePosition(x, y)) return {x, y};
  }
}

absl::Status PointMaze::ResetEpisode(Rng& rng) {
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
  Rng rng(seed);
  const auto [x, y] = SampleFreePosition(rng);
  return {x, y, 0.0, 0.0};
}

std::optional<std::vector<double>> PointMaze::SampleStartState(uint64_t seed) const {
  Rng rng(seed);
  const auto [x, y] = SampleFreePosition(rng);
  const double vx = rng.Uniform(-kStartSpeed, kStartSpeed), vy = rng.Uniform(-kStartSpeed, kStartSpeed);
  return std::vector<double>{x, y, vx, vy};
}

double PointMaze::DistanceToGoal(std::span<const double> goal) const {
  const mjData* d = data();
  return std::hypot(d->qpos[0] - goal[0], d->qpos[1] - goal[1]);
}

bool PointMaze::IsSuccess(std::span<const double> goal) const {
  return DistanceToGoal(goal) < kSuccessRadius;
}

}  // namespace sparseplan::sim
