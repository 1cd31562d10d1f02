#include "sim/block_push.h"

#include <cmath>
#include <utility>

namespace sparseplan::sim {

absl::StatusOr<std::unique_ptr<BlockPush>> BlockPush::Create(const EnvOptions& options) {
  absl::StatusOr<ModelPtr> model = LoadEnvModel(options, "block_push.xml");
  if (!model.ok()) return model.status();
  if (absl::Status s = CheckPusherModel(model->get(), "blockpush"); !s.ok()) return s;
  for (const char* joint :
       {"block_1_x", "block_1_y", "block_1_rot", "block_2_x", "block_2_y", "block_2_rot"}) {
    if (mj_name2id(model->get(), mjOBJ_JOINT, joint) < 0) {
      return absl::InvalidArgumentError("blockpush: the model needs joints block_{1,2}_{x,y,rot}");
    }
  }
  absl::StatusOr<DataPtr> data = MakeData(model->get());
  if (!data.ok()) return data.status();
  return std::unique_ptr<BlockPush>(new BlockPush(options, *std::move(model), *std::move(data)));
}

BlockPush::BlockPush(const EnvOptions& options, ModelPtr model, DataPtr data)
    : PusherEnv("blockpush", options, std::move(model), std::move(data)) {
  block_qpos_[0] = QposOf("block_1_x");
  block_qvel_[0] = QvelOf("block_1_x");
  block_qpos_[1] = QposOf("block_2_x");
  block_qvel_[1] = QvelOf("block_2_x");
}

absl::Status BlockPush::ResetEpisode(Rng& rng) {
  mjData* d = mutable_data();
  double b[2][2];
  do {
    for (auto& p : b) p[0] = rng.Uniform(-1.8, 1.8), p[1] = rng.Uniform(-1.8, 0.3);
  } while (std::hypot(b[0][0] - b[1][0], b[0][1] - b[1][1]) < 0.8);
  double ax, ay;
  do {
    ax = rng.Uniform(-2.0, 2.0);
    ay = rng.Uniform(-2.0, 2.0);
  } while (std::hypot(ax - b[0][0], ay - b[0][1]) < 0.6 || std::hypot(ax - b[1][0], ay - b[1][1]) < 0.6);
  d->qpos[agent_qpos_] = ax;
  d->qpos[agent_qpos_ + 1] = ay;
  for (int i = 0; i < 2; ++i) {
    d->qpos[block_qpos_[i]] = b[i][0];
    d->qpos[block_qpos_[i] + 1] = b[i][1];
    d->qpos[block_qpos_[i] + 2] = rng.Uniform(-0.8, 0.8);
  }
  return absl::OkStatus();
}

std::vector<double> BlockPush::State() const {
  const mjData* d = data();
  std::vector<double> s = {d->qpos[agent_qpos_], d->qpos[agent_qpos_ + 1]};
  for (int i = 0; i < 2; ++i) s.insert(s.end(), d->qpos + block_qpos_[i], d->qpos + block_qpos_[i] + 3);
  s.push_back(d->qvel[agent_qvel_]);
  s.push_back(d->qvel[agent_qvel_ + 1]);
  for (int i = 0; i < 2; ++i) s.insert(s.end(), d->qvel + block_qvel_[i], d->qvel + block_qvel_[i] + 3);
  return s;
}

absl::Status BlockPush::SetState(std::span<const double> s) {
  if (absl::Status status = CheckStateSize(s); !status.ok()) return status;
  mjData* d = mutable_data();
  d->qpos[agent_qpos_] = s[0];
  d->qpos[agent_qpos_ + 1] = s[1];
  d->qvel[agent_qvel_] = s[8];
  d->qvel[agent_qvel_ + 1] = s[9];
  for (int i = 0; i < 2; ++i) {
    for (int k = 0; k < 3; ++k) {
      d->qpos[block_qpos_[i] + k] = s[2 + 3 * i + k];
      d->qvel[block_qvel_[i] + k] = s[10 + 3 * i + k];
    }
  }
  return AfterStateChange();
}

std::vector<double> BlockPush::SampleGoalState(uint64_t seed) const {
  Rng rng(seed);
  std::vector<double> g(16, 0.0);
  g[0] = rng.Uniform(-2.0, 2.0);
  g[1] = rng.Uniform(-2.0, -0.5);
  for (int i = 0; i < 2; ++i) {
    g[2 + 3 * i] = kTargets[i][0];
    g[3 + 3 * i] = kTargets[i][1];
  }
  return g;
}

double BlockPush::DistanceToGoal(std::span<const double> goal) const {
  const mjData* d = data();
  double sum = 0;
  for (int i = 0; i < 2; ++i) {
    sum +=
        std::hypot(d->qpos[block_qpos_[i]] - goal[2 + 3 * i], d->qpos[block_qpos_[i] + 1] - goal[3 + 3 * i]);
  }
  return sum;
}

bool BlockPush::IsSuccess(std::span<const double> goal) const {
  const mjData* d = data();
  for (int i = 0; i < 2; ++i) {
    if (std::hypot(d->qpos[block_qpos_[i]] - goal[2 + 3 * i],
                   d->qpos[block_qpos_[i] + 1] - goal[3 + 3 * i]) >= kTargetRadius) {
      return false;
    }
  }
  return true;
}

}  // namespace sparseplan::sim
