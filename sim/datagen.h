// RunDatagen: generates a dataset of trajectories for one env (layout in sim/dataset_format.h).
//
// Shards are generated in parallel (one env, renderer and policy per worker thread) and each is written
// atomically, so an interrupted run resumes where it stopped: shards already on disk that pass
// verification are kept. Episode i's seed is MixSeed(seed, i), so the data does not depend on the
// number of threads or on resuming.
#ifndef SPARSEPLAN_SIM_DATAGEN_H_
#define SPARSEPLAN_SIM_DATAGEN_H_

#include <cstdint>
#include <functional>
#include <string>

#include "absl/status/statusor.h"
#include "sim/policy.h"

namespace sparseplan::sim {

struct DatagenOptions {
  std::string env = "pointmaze";   // registry name
  std::string variant = "";        // EnvOptions::variant
  std::string out_dir;             // created if missing; REQUIRED
  int64_t episodes = 2000;         // number of trajectories
  int64_t steps = 100;             // env steps per trajectory
  int64_t episodes_per_shard = 0;  // 0: about 256 MiB of frames per shard
  int image_size = 224;            // frame size
  int frameskip = 5;               // recorded in dataset.json as the training frameskip
  uint64_t seed = 0;
  int threads = 0;              // 0: one per hardware thread
  std::string policy = "";      // "random", "expert" or "" (the env's reference policy)
  ExpertOptions expert;         // policy "expert": its noise and speed (sim/policy.h)
  std::string assets_dir = "";  // EnvOptions::assets_dir
  // Called after each finished episode with (episodes done, total), from worker threads but never
  // concurrently. Optional.
  std::function<void(int64_t, int64_t)> progress;
};

struct DatagenResult {
  int64_t shards_written = 0;
  int64_t shards_reused = 0;  // already present and valid (resume)
  int64_t steps = 0;          // total env steps in the dataset
};

// Generates (or completes) the dataset in options.out_dir. FailedPrecondition when the folder holds a
// dataset made with other settings; errors from the env, the policy or the file system otherwise.
absl::StatusOr<DatagenResult> RunDatagen(const DatagenOptions& options);

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_DATAGEN_H_
