#include "sim/push_t.h"

#include <cmath>
#include <utility>

namespace sparseplan::sim {

double WrapAngle(double a) { return std::remainder(a, 2.0 * std::numbers::pi); }

absl::StatusOr<std::unique_ptr<PushT>> PushT::Create(const EnvOptions& options) {
  absl::StatusOr<ModelPtr> model = LoadEnvModel(options, "push_t.xml");
  if (!model.ok()) return model.status();
  if (absl::Status s = CheckPusherModel(model->get(), "pusht"); !s.ok()) return s;
  for (const char* joint : {"block_x", "block_y", "block_rot"}) {
    if (mj_name2id(model->get(), mjOBJ_JOINT, joint) < 0) {
      return absl::InvalidArgumentError("pusht: the model needs joints block_x, block_y, block_rot");
    }
  }
  absl::StatusOr<DataPtr> data = MakeData(model->get());
  if (!data.ok()) return data.status();
  return std::unique_ptr<PushT>(new PushT(options, *std::move(model), *std::move(data)));
}

PushT::PushT(const EnvOptions& options, ModelPtr model, DataPtr data)
    : PusherEnv("pusht", options, std::move(model), std::move(data)) {
  block_qpos_ = QposOf("block_x");
  block_qvel_ = QvelOf("block_x");
}

std::vector<double> PushT::RandomLayout(Rng& rng) {
  const double bx = rng.Uniform(-1.5, 1.5), by = rng.Uniform(-1.5, 1.5);
  const double angle = rng.Uniform(-std::numbers::pi, std::numbers::pi);
  double ax, ay;
  do {  // the pusher starts clear of the block (the T fits in a circle of radius ~0.8)
    ax = rng.Uniform(-2.0, 2.0);
    ay = rng.Uniform(-2.0, 2.0);
  } while (std::hypot(ax - bx, ay - by) < 1.0);
  return {ax, ay, bx, by, angle, 0, 0, 0, 0, 0};
}

absl::Status PushT::ResetEpisode(Rng& rng) {
  const std::vector<double> s = RandomLayout(rng);
  mjData* d = mutable_data();
  d->qpos[agent_qpos_] = s[0];
  d->qpos[agent_qpos_ + 1] = s[1];
  d->qpos[block_qpos_] = s[2];
  d->qpos[block_qpos_ + 1] = s[3];
  d->qpos[block_qpos_ + 2] = s[4];
  return absl::OkStatus();
}

std::vector<double> PushT::State() const {
  const mjData* d = data();
  return {d->qpos[agent_qpos_],     d->qpos[agent_qpos_ + 1], d->qpos[block_qpos_],
          d->qpos[block_qpos_ + 1], d->qpos[block_qpos_ + 2], d->qvel[agent_qvel_],
          d->qvel[agent_qvel_ + 1], d->qvel[block_qvel_],     d->qvel[block_qvel_ + 1],
          d->qvel[block_qvel_ + 2]};
}

absl::Status PushT::SetState(std::span<const double> s) {
  if (absl::Status status = CheckStateSize(s); !status.ok()) return status;
  mjData* d = mutable_data();
  d->qpos[agent_qpos_] = s[0];
  d->qpos[agent_qpos_ + 1] = s[1];
  d->qpos[block_qpos_] = s[2];
  d->qpos[block_qpos_ + 1] = s[3];
  d->qpos[block_qpos_ + 2] = s[4];
  d->qvel[agent_qvel_] = s[5];
  d->qvel[agent_qvel_ + 1] = s[6];
  d->qvel[block_qvel_] = s[7];
  d->qvel[block_qvel_ + 1] = s[8];
  d->qvel[block_qvel_ + 2] = s[9];
  return AfterStateChange();
}

std::vector<double> PushT::SampleGoalState(uint64_t seed) const {
  Rng rng(seed);
  return RandomLayout(rng);
}

namespace {
double PositionError(const std::vector<double>& s, std::span<const double> g) {
  double sum = 0;
  for (int i = 0; i < 4; ++i) sum += (s[i] - g[i]) * (s[i] - g[i]);
  return std::sqrt(sum);
}
}  // namespace

bool PushT::IsSuccess(std::span<const double> goal) const {
  const std::vector<double> s = State();
  return PositionError(s, goal) < kPositionTolerance && std::abs(WrapAngle(s[4] - goal[4])) < kAngleTolerance;
}

double PushT::DistanceToGoal(std::span<const double> goal) const {
  const std::vector<double> s = State();
  return PositionError(s, goal) + kAngleWeight * std::abs(WrapAngle(s[4] - goal[4]));
}

}  // namespace sparseplan::sim
