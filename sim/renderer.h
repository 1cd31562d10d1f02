// Renderer: offscreen rendering of a MuJoCo scene with OSMesa (software GL, no display needed).
//
// Each Renderer owns one OSMesa context and the mjrContext built for one model inside it. GL contexts
// are never shared: Render makes this renderer's context current on the calling thread, so a Renderer
// may move between threads but must not be used by two threads at once. Separate Renderers render
// concurrently on separate threads. Frames are a pure function of the model and the state: the same
// state always gives the same bytes (no multisampling by default, no time-dependent effects).
//
// Binaries that link this file must link exactly one GL platform, OSMesa: MuJoCo 2.2 resolves GL entry
// points through whichever platform library is loaded, and with libEGL loaded an OSMesa context cannot
// load GL.
#ifndef SPARSEPLAN_SIM_RENDERER_H_
#define SPARSEPLAN_SIM_RENDERER_H_

#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "mujoco/mujoco.h"

namespace sparseplan::sim {

struct RendererOptions {
  int width = 224;   // frame width in pixels; the model's offscreen buffer must be at least this wide
  int height = 224;  // frame height in pixels
  std::string camera = "top";  // name of a fixed camera in the model
};

// Sets the model's offscreen buffer size and sample count before a Renderer is created for it.
// samples = 0 turns multisampling off (the default for env frames: sharper and cheaper at 64 px).
void ConfigureOffscreen(mjModel* model, int width, int height, int samples);

class Renderer {
 public:
  // Creates the GL context and uploads `model`'s assets. `model` must outlive the Renderer and must not
  // change its visual settings afterwards. Errors: no such camera, buffer smaller than the frame, GL
  // context creation failure.
  static absl::StatusOr<std::unique_ptr<Renderer>> Create(const mjModel* model,
                                                          const RendererOptions& options);

  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  int width() const { return options_.width; }
  int height() const { return options_.height; }

  // Renders the scene of `data` (positions must be current: run mj_forward after changing qpos) into
  // `rgb`, row-major (height, width, 3), top row first. REQUIRES: rgb.size() == width * height * 3.
  // `data` is only read, though MuJoCo's API takes it mutable.
  absl::Status Render(mjData* data, std::span<uint8_t> rgb);

 private:
  struct Gl;
  explicit Renderer(const mjModel* model, const RendererOptions& options);

  const mjModel* model_;
  RendererOptions options_;
  std::unique_ptr<Gl> gl_;
};

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_RENDERER_H_
