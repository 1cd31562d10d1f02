// PusherEnv: the common part of PushT and Block Pushing: a disc pusher on a [-2.56, 2.56]^2 table
// (1 unit = 100 px of the reference's 512 px canvas) that follows relative position targets through a
// PD controller, as in the reference: each action sets target = pusher xy + kActionScale * action, and
// every physics step applies acceleration kp (target - xy) - kv v (kp 100, kv 20: critically damped).
// 10 physics steps of 0.01 s make one action (10 Hz control, 100 Hz simulation as the reference).
#ifndef SPARSEPLAN_SIM_PUSHER_ENV_H_
#define SPARSEPLAN_SIM_PUSHER_ENV_H_

#include <string>

#include "sim/mujoco_env.h"

namespace sparseplan::sim {

class PusherEnv : public MujocoEnv {
 public:
  static constexpr double kActionScale = 1.0;  // units of target offset per unit action (100 px)
  static constexpr double kKp = 100.0;         // 1/s^2
  static constexpr double kKv = 20.0;          // 1/s
  static constexpr double kTableHalf = 2.56;
  static constexpr double kPusherRadius = 0.15;
  static constexpr int kFrameSkip = 10;

  int proprio_dim() const override { return 4; }
  // Pusher x, y, vx, vy.
  std::vector<double> Proprio() const override;

 protected:
  // Looks up the pusher joints "agent_x" / "agent_y" and actuators; InvalidArgument if absent.
  static absl::Status CheckPusherModel(const mjModel* model, const std::string& env);
  PusherEnv(std::string name, const EnvOptions& options, ModelPtr model, DataPtr data);

  absl::Status Advance(std::span<const double> action) override;

  // qpos / qvel addresses of a named joint (REQUIRES: it exists, checked at creation).
  int QposOf(const char* joint) const;
  int QvelOf(const char* joint) const;

  int agent_qpos_ = 0;  // agent_x; agent_y follows
  int agent_qvel_ = 0;

 private:
  double agent_mass_ = 1.0;
};

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_PUSHER_ENV_H_
