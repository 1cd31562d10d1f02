// MuJoCo runtime glue: error handlers, model loading, and cheap physics-state save/restore.
//
// MuJoCo 2.2's default error handler prints, waits for Enter on stdin and exits the process. The handlers
// installed here turn a MuJoCo error into a C++ exception that is caught inside this module (and only here)
// and returned as an absl::Status, and route warnings to a per-thread buffer. Unstable simulation
// (bad qacc/qpos/qvel, full contact or constraint buffers) shows up as warning counters in mjData, which
// CheckWarnings() turns into an error value.
#ifndef SPARSEPLAN_SIM_MUJOCO_RUNTIME_H_
#define SPARSEPLAN_SIM_MUJOCO_RUNTIME_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/functional/function_ref.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "mujoco/mujoco.h"

namespace sparseplan::sim {

// Installs the error and warning handlers (once per process; later calls are no-ops). Every function of
// this module calls it, so callers need not. Thread-safe.
void InstallMujocoHandlers();

struct MjModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct MjDataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using ModelPtr = std::unique_ptr<mjModel, MjModelDeleter>;
using DataPtr = std::unique_ptr<mjData, MjDataDeleter>;

// Runs `fn` (which calls MuJoCo) and returns Internal naming `what` when MuJoCo raises an error inside it,
// instead of letting the error escape. Any mjData that `fn` touched must be reset after an error.
absl::Status GuardMujoco(const char* what, absl::FunctionRef<void()> fn);

// Loads an MJCF file. Errors (missing file, parse or compile error, features MuJoCo 2.2 rejects) return
// InvalidArgument with MuJoCo's message and the path. Thread-safe.
absl::StatusOr<ModelPtr> LoadModel(const std::string& path);

// Same, from an MJCF string (tests); `name` is used in messages.
absl::StatusOr<ModelPtr> LoadModelFromString(const std::string& xml, const std::string& name);

// Allocates mjData for `model` and runs mj_forward. Errors if MuJoCo reports one (e.g. out of memory).
absl::StatusOr<DataPtr> MakeData(const mjModel* model);

// Advances `data` by `nsteps` calls of mj_step. A MuJoCo error or an instability warning returns
// Internal/FailedPrecondition naming `what`; `data` must then be reset (mj_resetData) before reuse.
// REQUIRES: `data` belongs to `model`; no other thread uses `data`.
absl::Status StepPhysics(const mjModel* model, mjData* data, int nsteps, const char* what);

// Runs mj_forward (derived quantities for rendering and contacts) with the same error mapping.
absl::Status ForwardPhysics(const mjModel* model, mjData* data, const char* what);

// Returns an error when `data` carries instability or buffer-full warnings, then clears the counters.
absl::Status CheckWarnings(mjData* data, const char* what);

// The integration state: time, qpos, qvel, act and mocap poses. Copying these arrays costs well under a
// microsecond where mj_copyData costs tens (it copies the whole arena). Warm-starting is disabled in the
// env models, so restoring this state and stepping reproduces an uninterrupted run bit for bit.
struct PhysicsState {
  double time = 0;
  std::vector<double> qpos;        // (nq)
  std::vector<double> qvel;        // (nv)
  std::vector<double> act;         // (na)
  std::vector<double> mocap_pos;   // (nmocap, 3)
  std::vector<double> mocap_quat;  // (nmocap, 4)
};

// Copies the state arrays of `data` into `state` (resizing it).
void SaveState(const mjModel* model, const mjData* data, PhysicsState* state);

// Writes `state` into `data` and clears ctrl and warnings. Does not run mj_forward. InvalidArgument when
// the sizes do not match the model.
absl::Status RestoreState(const mjModel* model, const PhysicsState& state, mjData* data);

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_MUJOCO_RUNTIME_H_
