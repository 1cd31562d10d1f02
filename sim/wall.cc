#include "sim/wall.h"

#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"

namespace sparseplan::sim {
namespace {

constexpr double kSegmentHalfLength = 3.0;  // divider segments in wall.xml
constexpr double kRoomInner = 0.15 + 0.25;  // divider half-thickness + agent radius + margin
constexpr double kRoomOuter = 3.0 - 0.25;   // border face - agent radius - margin

// A uniform point in the room on side `side` (-1 left, +1 right).
std::pair<double, double> PointInRoom(Rng& rng, double side) {
  return {side * rng.Uniform(kRoomInner, kRoomOuter), rng.Uniform(-kRoomOuter, kRoomOuter)};
}

}  // namespace

absl::StatusOr<std::unique_ptr<Wall>> Wall::Create(const EnvOptions& options) {
  const bool reference = options.variant.empty() || options.variant == "reference";
  if (!reference && options.variant != "random-door") {
    return absl::InvalidArgumentError(
        absl::StrCat("wall: unknown variant '", options.variant, "' (expected reference or random-door)"));
  }
  const double max_speed = reference ? 8.0 : 4.0;
  absl::StatusOr<ModelPtr> model = LoadEnvModel(options, "wall.xml");
  if (!model.ok()) return model.status();
  mjModel* m = model->get();
  const int upper = mj_name2id(m, mjOBJ_BODY, "divider_upper");
  const int lower = mj_name2id(m, mjOBJ_BODY, "divider_lower");
  if (m->nq != 2 || m->nu != 2 || upper < 0 || lower < 0 || m->body_mocapid[upper] < 0 ||
      m->body_mocapid[lower] < 0) {
    return absl::InvalidArgumentError(
        "wall: the model must have 2 slide joints, 2 actuators and 2 mocap dividers");
  }
  for (int i = 0; i < m->nu; ++i) {  // the velocity actuators' range follows the layout's speed
    m->actuator_ctrlrange[2 * i] = -max_speed;
    m->actuator_ctrlrange[2 * i + 1] = max_speed;
  }
  absl::StatusOr<DataPtr> data = MakeData(m);
  if (!data.ok()) return data.status();
  return std::unique_ptr<Wall>(new Wall(options, *std::move(model), *std::move(data), m->body_mocapid[upper],
                                        m->body_mocapid[lower], max_speed, reference));
}

Wall::Wall(const EnvOptions& options, ModelPtr model, DataPtr data, int upper, int lower, double max_speed,
           bool fixed_door)
    : MujocoEnv("wall", options, std::move(model), std::move(data), /*frame_skip=*/5,
                ActionBounds{{-1.0, -1.0}, {1.0, 1.0}}),
      upper_mocap_(upper),
      lower_mocap_(lower),
      max_speed_(max_speed),
      fixed_door_(fixed_door) {}

void Wall::PlaceDoor(double door) {
  door_ = door;
  mjData* d = mutable_data();
  d->mocap_pos[3 * upper_mocap_ + 1] = door + kDoorHalfWidth + kSegmentHalfLength;
  d->mocap_pos[3 * lower_mocap_ + 1] = door - kDoorHalfWidth - kSegmentHalfLength;
}

absl::Status Wall::ResetEpisode(Rng& rng) {
  PlaceDoor(fixed_door_ ? 0.0 : rng.Uniform(-kMaxDoor, kMaxDoor));
  const double side = rng.Uniform() < 0.5 ? -1.0 : 1.0;
  const auto [x, y] = PointInRoom(rng, side);
  mjData* d = mutable_data();
  d->qpos[0] = x;
  d->qpos[1] = y;
  return absl::OkStatus();
}

absl::Status Wall::Advance(std::span<const double> action) {
  const double velocity[2] = {action[0] * max_speed_, action[1] * max_speed_};
  return MujocoEnv::Advance(velocity);
}

std::vector<double> Wall::State() const {
  const mjData* d = data();
  return {d->qpos[0], d->qpos[1], d->qvel[0], d->qvel[1], door_};
}

absl::Status Wall::SetState(std::span<const double> state) {
  if (absl::Status s = CheckStateSize(state); !s.ok()) return s;
  if (std::abs(state[4]) > kMaxDoor) {
    return absl::InvalidArgumentError("wall: state[4] (door) is outside [-1.8, 1.8]");
  }
  mjData* d = mutable_data();
  d->qpos[0] = state[0];
  d->qpos[1] = state[1];
  d->qvel[0] = state[2];
  d->qvel[1] = state[3];
  PlaceDoor(state[4]);
  return AfterStateChange();
}

std::vector<double> Wall::Proprio() const { return {data()->qpos[0], data()->qpos[1]}; }

std::vector<double> Wall::SampleGoalState(uint64_t seed) const {
  Rng rng(seed);
  const double side = data()->qpos[0] < 0 ? 1.0 : -1.0;
  const auto [x, y] = PointInRoom(rng, side);
  return {x, y, 0.0, 0.0, door_};
}

double Wall::DistanceToGoal(std::span<const double> goal) const {
  return std::hypot(data()->qpos[0] - goal[0], data()->qpos[1] - goal[1]);
}

bool Wall::IsSuccess(std::span<const double> goal) const { return DistanceToGoal(goal) < kSuccessRadius; }

}  // namespace sparseplan::sim
