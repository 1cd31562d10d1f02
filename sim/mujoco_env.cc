#include "sim/mujoco_env.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"

#ifndef SPARSEPLAN_SIM_ASSETS_DIR
#error "SPARSEPLAN_SIM_ASSETS_DIR must name the source tree's sim/assets folder"
#endif

namespace sparseplan::sim {

std::string ResolveAssetsDir(const EnvOptions& options) {
  return options.assets_dir.empty() ? std::string(SPARSEPLAN_SIM_ASSETS_DIR) : options.assets_dir;
}

absl::StatusOr<ModelPtr> MujocoEnv::LoadEnvModel(const EnvOptions& options, const std::string& xml_file) {
  if (options.image_size < 8 || options.image_size > 2048) {
    return absl::InvalidArgumentError(
        absl::StrCat("image_size ", options.image_size, " is outside [8, 2048]"));
  }
  if (options.multisamples < 0 || options.multisamples > 16) {
    return absl::InvalidArgumentError(
        absl::StrCat("multisamples ", options.multisamples, " is outside [0, 16]"));
  }
  absl::StatusOr<ModelPtr> model = LoadModel(ResolveAssetsDir(options) + "/" + xml_file);
  if (!model.ok()) return model.status();
  ConfigureOffscreen(model->get(), options.image_size, options.image_size, options.multisamples);
  return model;
}

MujocoEnv::MujocoEnv(std::string name, const EnvOptions& options, ModelPtr model, DataPtr data,
                     int frame_skip, ActionBounds bounds)
    : name_(std::move(name)),
      options_(options),
      model_(std::move(model)),
      data_(std::move(data)),
      frame_skip_(frame_skip),
      bounds_(std::move(bounds)) {}

absl::StatusOr<Observation> MujocoEnv::Reset(uint64_t seed) {
  ready_ = false;
  if (absl::Status s = GuardMujoco(name_.c_str(), [&] { mj_resetData(model_.get(), data_.get()); });
      !s.ok()) {
    return s;
  }
  Rng rng(seed);
  if (absl::Status s = ResetEpisode(rng); !s.ok()) return s;
  if (absl::Status s = ForwardPhysics(model_.get(), data_.get(), name_.c_str()); !s.ok()) return s;
  ready_ = true;
  return MakeObservation();
}

absl::StatusOr<Observation> MujocoEnv::Step(std::span<const double> action) {
  if (!ready_) {
    return absl::FailedPreconditionError(absl::StrCat(name_, ": Step before Reset or after a physics error"));
  }
  if (action.size() != bounds_.low.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(name_, ": action has ", action.size(), " values, expected ", bounds_.low.size()));
  }
  clipped_.resize(action.size());
  for (size_t i = 0; i < action.size(); ++i) {
    if (!std::isfinite(action[i])) {
      return absl::InvalidArgumentError(absl::StrCat(name_, ": action[", i, "] is not finite"));
    }
    clipped_[i] = std::clamp(action[i], bounds_.low[i], bounds_.high[i]);
  }
  if (absl::Status s = Advance(clipped_); !s.ok()) {
    ready_ = false;
    return s;
  }
  return MakeObservation();
}

absl::Status MujocoEnv::Advance(std::span<const double> action) {
  std::copy(action.begin(), action.end(), data_->ctrl);
  return StepPhysics(model_.get(), data_.get(), frame_skip_, name_.c_str());
}

absl::Status MujocoEnv::Render(std::span<uint8_t> rgb) {
  if (renderer_ == nullptr) {
    RendererOptions ro;
    ro.width = ro.height = options_.image_size;
    absl::StatusOr<std::unique_ptr<Renderer>> r = Renderer::Create(model_.get(), ro);
    if (!r.ok()) return r.status();
    renderer_ = *std::move(r);
  }
  // mj_step leaves body poses one step behind qpos; bring them up to date before drawing.
  if (absl::Status s = ForwardPhysics(model_.get(), data_.get(), name_.c_str()); !s.ok()) return s;
  return renderer_->Render(data_.get(), rgb);
}

absl::StatusOr<std::vector<double>> MujocoEnv::RestingState(std::span<const double> state) {
  if (absl::Status s = SetState(state); !s.ok()) return s;
  for (int i = 0; i < model_->nv; ++i) data_->qvel[i] = 0;
  if (absl::Status s = AfterStateChange(); !s.ok()) return s;
  return State();
}

absl::Status MujocoEnv::AfterStateChange() {
  absl::Status s = ForwardPhysics(model_.get(), data_.get(), name_.c_str());
  ready_ = s.ok();
  return s;
}

absl::Status MujocoEnv::CheckStateSize(std::span<const double> state) const {
  if (state.size() != static_cast<size_t>(state_dim())) {
    return absl::InvalidArgumentError(
        absl::StrCat(name_, ": state has ", state.size(), " values, expected ", state_dim()));
  }
  for (size_t i = 0; i < state.size(); ++i) {
    if (!std::isfinite(state[i]))
      return absl::InvalidArgumentError(absl::StrCat(name_, ": state[", i, "] is not finite"));
  }
  return absl::OkStatus();
}

absl::StatusOr<Observation> MujocoEnv::MakeObservation() {
  Observation obs;
  obs.proprio = Proprio();
  if (options_.render) {
    obs.rgb.resize(static_cast<size_t>(options_.image_size) * options_.image_size * 3);
    if (absl::Status s = Render(obs.rgb); !s.ok()) return s;
  }
  return obs;
}

}  // namespace sparseplan::sim
