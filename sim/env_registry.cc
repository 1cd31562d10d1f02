#include "sim/env_registry.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "sim/block_push.h"
#include "sim/point_maze.h"
#include "sim/push_t.h"
#include "sim/wall.h"

namespace sparseplan::sim {
namespace {

template <typename T>
absl::StatusOr<std::unique_ptr<Env>> Upcast(absl::StatusOr<std::unique_ptr<T>> env) {
  if (!env.ok()) return env.status();
  return std::unique_ptr<Env>(*std::move(env));
}

}  // namespace

const std::vector<std::string>& EnvNames() {
  static const std::vector<std::string> kNames = {"pointmaze", "wall", "pusht", "blockpush"};
  return kNames;
}

absl::StatusOr<std::unique_ptr<Env>> MakeEnv(const std::string& name, const EnvOptions& options) {
  if (name == "pointmaze") return Upcast(PointMaze::Create(options));
  if (name == "wall") return Upcast(Wall::Create(options));
  if (name == "pusht") return Upcast(PushT::Create(options));
  if (name == "blockpush") return Upcast(BlockPush::Create(options));
  return absl::NotFoundError(
      absl::StrCat("unknown env '", name, "' (known: ", absl::StrJoin(EnvNames(), ", "), ")"));
}

}  // namespace sparseplan::sim
