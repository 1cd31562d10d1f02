// Block Pushing: push a red and a green block into the red and green target squares with a disc
// pusher (pusher, units and controller in sim/pusher_env.h). Blocks are 0.4 cubes starting in the lower
// part of the table; targets are 0.6 squares centred at (-1.2, 1.5) and (1.2, 1.5).
//   action  (2): relative position target in [-1, 1]^2 (x 1 unit = 100 px)
//   state  (16): pusher x, y, block 1 x, y, angle, block 2 x, y, angle, then the same 8 velocities
//   proprio (4): pusher x, y, vx, vy
//   success: each block's centre within 0.25 of its goal position (the pusher does not count)
//   distance: sum of the two blocks' distances to their goal positions
#ifndef SPARSEPLAN_SIM_BLOCK_PUSH_H_
#define SPARSEPLAN_SIM_BLOCK_PUSH_H_

#include <memory>
#include <vector>

#include "sim/pusher_env.h"

namespace sparseplan::sim {

class BlockPush : public PusherEnv {
 public:
  static constexpr double kBlockHalf = 0.2;
  static constexpr double kTargetRadius = 0.25;
  static constexpr double kTargets[2][2] = {{-1.2, 1.5}, {1.2, 1.5}};

  static absl::StatusOr<std::unique_ptr<BlockPush>> Create(const EnvOptions& options);

  int state_dim() const override { return 16; }
  std::vector<double> State() const override;
  absl::Status SetState(std::span<const double> state) override;
  // Both blocks on their targets (angle 0), the pusher somewhere in the lower half.
  std::vector<double> SampleGoalState(uint64_t seed) const override;
  bool IsSuccess(std::span<const double> goal) const override;
  double DistanceToGoal(std::span<const double> goal) const override;

 private:
  BlockPush(const EnvOptions& options, ModelPtr model, DataPtr data);

  absl::Status ResetEpisode(Rng& rng) override;

  int block_qpos_[2] = {0, 0};
  int block_qvel_[2] = {0, 0};
};

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_BLOCK_PUSH_H_
