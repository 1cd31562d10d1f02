#include "sim/pusher_env.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"

namespace sparseplan::sim {

absl::Status PusherEnv::CheckPusherModel(const mjModel* m, const std::string& env) {
  if (mj_name2id(m, mjOBJ_JOINT, "agent_x") < 0 || mj_name2id(m, mjOBJ_JOINT, "agent_y") < 0 || m->nu != 2 ||
      mj_name2id(m, mjOBJ_BODY, "agent") < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(env, ": the model needs joints agent_x, agent_y and 2 motors"));
  }
  return absl::OkStatus();
}

PusherEnv::PusherEnv(std::string name, const EnvOptions& options, ModelPtr model, DataPtr data)
    : MujocoEnv(std::move(name), options, std::move(model), std::move(data), kFrameSkip,
                ActionBounds{{-1.0, -1.0}, {1.0, 1.0}}) {
  agent_qpos_ = QposOf("agent_x");
  agent_qvel_ = QvelOf("agent_x");
  agent_mass_ = this->model()->body_mass[mj_name2id(this->model(), mjOBJ_BODY, "agent")];
}

int PusherEnv::QposOf(const char* joint) const {
  return model()->jnt_qposadr[mj_name2id(model(), mjOBJ_JOINT, joint)];
}
int PusherEnv::QvelOf(const char* joint) const {
  return model()->jnt_dofadr[mj_name2id(model(), mjOBJ_JOINT, joint)];
}

std::vector<double> PusherEnv::Proprio() const {
  const mjData* d = data();
  return {d->qpos[agent_qpos_], d->qpos[agent_qpos_ + 1], d->qvel[agent_qvel_], d->qvel[agent_qvel_ + 1]};
}

absl::Status PusherEnv::Advance(std::span<const double> action) {
  mjData* d = mutable_data();
  const double limit = kTableHalf - kPusherRadius;
  double target[2];
  for (int i = 0; i < 2; ++i) {
    target[i] = std::clamp(d->qpos[agent_qpos_ + i] + kActionScale * action[i], -limit, limit);
  }
  for (int step = 0; step < kFrameSkip; ++step) {
    for (int i = 0; i < 2; ++i) {
      const double acc = kKp * (target[i] - d->qpos[agent_qpos_ + i]) - kKv * d->qvel[agent_qvel_ + i];
      d->ctrl[i] = agent_mass_ * acc;
    }
    if (absl::Status s = StepPhysics(model(), d, 1, name().c_str()); !s.ok()) return s;
  }
  return absl::OkStatus();
}

}  // namespace sparseplan::sim
