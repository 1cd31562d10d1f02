#include "sim/renderer.h"

#include <GL/osmesa.h>

#include <cstring>
#include <vector>

#include "absl/strings/str_cat.h"
#include "sim/mujoco_runtime.h"

namespace sparseplan::sim {

struct Renderer::Gl {
  OSMesaContext context = nullptr;
  // OSMesa needs a default framebuffer; MuJoCo draws into its own offscreen FBO, so this stays tiny.
  std::vector<uint8_t> window = std::vector<uint8_t>(16 * 16 * 4);
  mjvScene scene;
  mjvCamera camera;
  mjvOption option;
  mjrContext context_mjr;
  bool scene_made = false;
  bool context_made = false;
  std::vector<uint8_t> bottom_up;  // (height, width, 3) as GL reads it, bottom row first

  bool MakeCurrent() {
    if (OSMesaGetCurrentContext() == context) return true;
    return OSMesaMakeCurrent(context, window.data(), GL_UNSIGNED_BYTE, 16, 16);
  }
};

void ConfigureOffscreen(mjModel* model, int width, int height, int samples) {
  model->vis.global.offwidth = width;
  model->vis.global.offheight = height;
  model->vis.quality.offsamples = samples;
}

Renderer::Renderer(const mjModel* model, const RendererOptions& options)
    : model_(model), options_(options), gl_(std::make_unique<Gl>()) {}

absl::StatusOr<std::unique_ptr<Renderer>> Renderer::Create(const mjModel* model,
                                                           const RendererOptions& options) {
  if (options.width <= 0 || options.height <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("renderer: frame size ", options.width, "x", options.height, " must be positive"));
  }
  if (model->vis.global.offwidth < options.width || model->vis.global.offheight < options.height) {
    return absl::InvalidArgumentError(absl::StrCat("renderer: offscreen buffer ", model->vis.global.offwidth,
                                                   "x", model->vis.global.offheight,
                                                   " is smaller than the frame ", options.width, "x",
                                                   options.height, " (call ConfigureOffscreen first)"));
  }
  const int camera_id = mj_name2id(model, mjOBJ_CAMERA, options.camera.c_str());
  if (camera_id < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("renderer: the model has no camera named '", options.camera, "'"));
  }
  std::unique_ptr<Renderer> renderer(new Renderer(model, options));
  Gl& gl = *renderer->gl_;
  gl.context = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
  if (gl.context == nullptr) return absl::InternalError("renderer: OSMesaCreateContextExt failed");
  if (!gl.MakeCurrent()) return absl::InternalError("renderer: OSMesaMakeCurrent failed");

  mjv_defaultScene(&gl.scene);
  mjv_defaultCamera(&gl.camera);
  mjv_defaultOption(&gl.option);
  mjr_defaultContext(&gl.context_mjr);
  gl.camera.type = mjCAMERA_FIXED;
  gl.camera.fixedcamid = camera_id;
  absl::Status status = GuardMujoco("renderer", [&] {
    mjv_makeScene(model, &gl.scene, 1000);
    gl.scene_made = true;
    mjr_makeContext(model, &gl.context_mjr, mjFONTSCALE_100);
    gl.context_made = true;
    mjr_setBuffer(mjFB_OFFSCREEN, &gl.context_mjr);
  });
  if (!status.ok()) return status;
  if (gl.context_mjr.currentBuffer != mjFB_OFFSCREEN) {
    return absl::InternalError("renderer: the GL context has no offscreen framebuffer");
  }
  // Flat, deterministic frames: no shadows, reflections, skybox or fog.
  gl.scene.flags[mjRND_SHADOW] = 0;
  gl.scene.flags[mjRND_REFLECTION] = 0;
  gl.scene.flags[mjRND_SKYBOX] = 0;
  gl.scene.flags[mjRND_FOG] = 0;
  gl.bottom_up.resize(static_cast<size_t>(options.width) * options.height * 3);
  return renderer;
}

Renderer::~Renderer() {
  if (gl_ == nullptr || gl_->context == nullptr) return;
  if (gl_->MakeCurrent()) {
    if (gl_->context_made) mjr_freeContext(&gl_->context_mjr);
  }
  if (gl_->scene_made) mjv_freeScene(&gl_->scene);
  OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0);
  OSMesaDestroyContext(gl_->context);
}

absl::Status Renderer::Render(mjData* data, std::span<uint8_t> rgb) {
  const size_t row = static_cast<size_t>(options_.width) * 3;
  if (rgb.size() != row * options_.height) {
    return absl::InvalidArgumentError(
        absl::StrCat("renderer: buffer of ", rgb.size(), " bytes, expected ", row * options_.height));
  }
  Gl& gl = *gl_;
  if (!gl.MakeCurrent()) return absl::InternalError("renderer: OSMesaMakeCurrent failed");
  const mjrRect viewport = {0, 0, options_.width, options_.height};
  absl::Status status = GuardMujoco("renderer", [&] {
    mjr_setBuffer(mjFB_OFFSCREEN, &gl.context_mjr);
    mjv_updateScene(model_, data, &gl.option, nullptr, &gl.camera, mjCAT_ALL, &gl.scene);
    mjr_render(viewport, &gl.scene, &gl.context_mjr);
    mjr_readPixels(gl.bottom_up.data(), nullptr, viewport, &gl.context_mjr);
  });
  if (!status.ok()) return status;
  for (int y = 0; y < options_.height; ++y) {
    std::memcpy(rgb.data() + y * row, gl.bottom_up.data() + (options_.height - 1 - y) * row, row);
  }
  return absl::OkStatus();
}

}  // namespace sparseplan::sim
