// MujocoEnv: the part of every Env that is the same across tasks: the model and its mjData, the
// renderer, episode bookkeeping, action checking and clipping, and error mapping. A task subclasses it and
// supplies the episode's initial state, how an action drives the actuators, and its state layout,
// goals and success test.
#ifndef SPARSEPLAN_SIM_MUJOCO_ENV_H_
#define SPARSEPLAN_SIM_MUJOCO_ENV_H_

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/ops/rng.h"
#include "sim/env.h"
#include "sim/mujoco_runtime.h"
#include "sim/renderer.h"

namespace sparseplan::sim {

// The folder holding the MJCF files: options.assets_dir, or the source tree's sim/assets when empty.
std::string ResolveAssetsDir(const EnvOptions& options);

class MujocoEnv : public Env {
 public:
  const std::string& name() const override { return name_; }
  int image_size() const override { return options_.image_size; }
  int action_dim() const override { return static_cast<int>(bounds_.low.size()); }
  ActionBounds action_bounds() const override { return bounds_; }
  double control_dt() const override { return model_->opt.timestep * frame_skip_; }

  absl::StatusOr<Observation> Reset(uint64_t seed) override;
  absl::StatusOr<Observation> Step(std::span<const double> action) override;
  absl::Status Render(std::span<uint8_t> rgb) override;
  absl::StatusOr<std::vector<double>> RestingState(std::span<const double> state) override;

  const mjModel* model() const { return model_.get(); }
  const mjData* data() const { return data_.get(); }

 protected:
  // Loads `xml_file` from the assets folder and sizes its offscreen buffer for the options.
  // `frame_skip` physics steps make one Step.
  static absl::StatusOr<ModelPtr> LoadEnvModel(const EnvOptions& options, const std::string& xml_file);

  MujocoEnv(std::string name, const EnvOptions& options, ModelPtr model, DataPtr data, int frame_skip,
            ActionBounds bounds);

  // Sets up a fresh episode in data() (already mj_resetData'd) from `rng`.
  virtual absl::Status ResetEpisode(Rng& rng) = 0;
  // Drives the physics through one Step with the clipped action. The default writes the action to ctrl
  // and runs frame_skip mj_steps.
  virtual absl::Status Advance(std::span<const double> action);
  // Called after a successful SetState in subclasses: recomputes derived quantities.
  absl::Status AfterStateChange();
  // Checks the state vector's size against state_dim().
  absl::Status CheckStateSize(std::span<const double> state) const;

  mjModel* mutable_model() { return model_.get(); }
  mjData* mutable_data() { return data_.get(); }
  int frame_skip() const { return frame_skip_; }
  const EnvOptions& options() const { return options_; }

 private:
  absl::StatusOr<Observation> MakeObservation();

  std::string name_;
  EnvOptions options_;
  ModelPtr model_;
  DataPtr data_;
  int frame_skip_;
  ActionBounds bounds_;
  std::unique_ptr<Renderer> renderer_;  // created on first Render
  bool ready_ = false;                  // false before the first Reset and after a physics error
  std::vector<double> clipped_;
};

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_MUJOCO_ENV_H_
