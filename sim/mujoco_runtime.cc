#include "sim/mujoco_runtime.h"

#include <cstring>
#include <mutex>
#include <stdexcept>
#include <string>

#include "absl/strings/str_cat.h"

namespace sparseplan::sim {
namespace {

// Thrown by the MuJoCo error handler and caught by every entry point of this file. MuJoCo's engine is C
// compiled with unwind tables (the x86-64 default), so the exception unwinds through it; the mjData it was
// working on is then in an undefined state and must be reset, which the callers' contracts say.
class MujocoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

void ThrowingErrorHandler(const char* msg) { throw MujocoError(msg); }

// Warnings are also recorded in mjData counters, which CheckWarnings reads; the text is kept per thread
// for the error message.
thread_local std::string last_warning;
void RecordingWarningHandler(const char* msg) { last_warning = msg; }

// mj_loadXML keeps global parser state in MuJoCo 2.2; serialize loads.
std::mutex& LoadMutex() {
  static std::mutex mu;
  return mu;
}

}  // namespace

void InstallMujocoHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_error = ThrowingErrorHandler;
    mju_user_warning = RecordingWarningHandler;
  });
}

absl::Status GuardMujoco(const char* what, absl::FunctionRef<void()> fn) {
  InstallMujocoHandlers();
  try {
    fn();
  } catch (const MujocoError& e) {
    return absl::InternalError(absl::StrCat(what, ": MuJoCo error: ", e.what()));
  }
  return absl::OkStatus();
}

absl::StatusOr<ModelPtr> LoadModel(const std::string& path) {
  InstallMujocoHandlers();
  char error[1024] = {0};
  mjModel* model = nullptr;
  try {
    std::lock_guard<std::mutex> lock(LoadMutex());
    model = mj_loadXML(path.c_str(), nullptr, error, sizeof(error));
  } catch (const MujocoError& e) {
    return absl::InvalidArgumentError(absl::StrCat("MuJoCo model ", path, ": ", e.what()));
  }
  if (model == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat("MuJoCo model ", path, ": ", error));
  }
  return ModelPtr(model);
}

absl::StatusOr<ModelPtr> LoadModelFromString(const std::string& xml, const std::string& name) {
  InstallMujocoHandlers();
  mjVFS vfs;
  mj_defaultVFS(&vfs);
  const std::string file = "model.xml";
  if (mj_makeEmptyFileVFS(&vfs, file.c_str(), static_cast<int>(xml.size())) != 0) {
    mj_deleteVFS(&vfs);
    return absl::ResourceExhaustedError(absl::StrCat("MuJoCo model ", name, ": VFS is full"));
  }
  const int index = mj_findFileVFS(&vfs, file.c_str());
  std::memcpy(vfs.filedata[index], xml.data(), xml.size());
  char error[1024] = {0};
  mjModel* model = nullptr;
  try {
    std::lock_guard<std::mutex> lock(LoadMutex());
    model = mj_loadXML(file.c_str(), &vfs, error, sizeof(error));
  } catch (const MujocoError& e) {
    std::snprintf(error, sizeof(error), "%s", e.what());
  }
  mj_deleteVFS(&vfs);
  if (model == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat("MuJoCo model ", name, ": ", error));
  }
  return ModelPtr(model);
}

absl::StatusOr<DataPtr> MakeData(const mjModel* model) {
  InstallMujocoHandlers();
  try {
    DataPtr data(mj_makeData(model));
    if (data == nullptr) return absl::ResourceExhaustedError("mj_makeData failed");
    mj_forward(model, data.get());
    return data;
  } catch (const MujocoError& e) {
    return absl::InternalError(absl::StrCat("MuJoCo: ", e.what()));
  }
}

absl::Status CheckWarnings(mjData* data, const char* what) {
  static constexpr int kFatal[] = {mjWARN_BADQACC, mjWARN_BADQVEL,     mjWARN_BADQPOS,
                                   mjWARN_BADCTRL, mjWARN_CONTACTFULL, mjWARN_CNSTRFULL};
  absl::Status status;
  for (int w : kFatal) {
    if (data->warning[w].number > 0 && status.ok()) {
      status = absl::FailedPreconditionError(
          absl::StrCat(what, ": unstable simulation at t=", data->time, " (MuJoCo warning ", w, ": ",
                       last_warning.empty() ? "see mjtWarning" : last_warning, ")"));
    }
  }
  for (int w = 0; w < mjNWARNING; ++w) data->warning[w].number = 0;
  last_warning.clear();
  return status;
}

absl::Status StepPhysics(const mjModel* model, mjData* data, int nsteps, const char* what) {
  absl::Status status = GuardMujoco(what, [&] {
    for (int i = 0; i < nsteps; ++i) mj_step(model, data);
  });
  if (!status.ok()) return status;
  return CheckWarnings(data, what);
}

absl::Status ForwardPhysics(const mjModel* model, mjData* data, const char* what) {
  absl::Status status = GuardMujoco(what, [&] { mj_forward(model, data); });
  if (!status.ok()) return status;
  return CheckWarnings(data, what);
}

void SaveState(const mjModel* m, const mjData* d, PhysicsState* s) {
  s->time = d->time;
  s->qpos.assign(d->qpos, d->qpos + m->nq);
  s->qvel.assign(d->qvel, d->qvel + m->nv);
  s->act.assign(d->act, d->act + m->na);
  s->mocap_pos.assign(d->mocap_pos, d->mocap_pos + 3 * m->nmocap);
  s->mocap_quat.assign(d->mocap_quat, d->mocap_quat + 4 * m->nmocap);
}

absl::Status RestoreState(const mjModel* m, const PhysicsState& s, mjData* d) {
  if (s.qpos.size() != static_cast<size_t>(m->nq) || s.qvel.size() != static_cast<size_t>(m->nv) ||
      s.act.size() != static_cast<size_t>(m->na) ||
      s.mocap_pos.size() != static_cast<size_t>(3 * m->nmocap) ||
      s.mocap_quat.size() != static_cast<size_t>(4 * m->nmocap)) {
    return absl::InvalidArgumentError(
        absl::StrCat("physics state sizes (", s.qpos.size(), ", ", s.qvel.size(), ", ", s.act.size(),
                     ") do not match the model (", m->nq, ", ", m->nv, ", ", m->na, ")"));
  }
  d->time = s.time;
  std::copy(s.qpos.begin(), s.qpos.end(), d->qpos);
  std::copy(s.qvel.begin(), s.qvel.end(), d->qvel);
  std::copy(s.act.begin(), s.act.end(), d->act);
  std::copy(s.mocap_pos.begin(), s.mocap_pos.end(), d->mocap_pos);
  std::copy(s.mocap_quat.begin(), s.mocap_quat.end(), d->mocap_quat);
  mju_zero(d->ctrl, m->nu);
  for (int w = 0; w < mjNWARNING; ++w) d->warning[w].number = 0;
  return absl::OkStatus();
}

}  // namespace sparseplan::sim
