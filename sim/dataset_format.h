// The on-disk layout of a simulated-trajectory dataset, shared by the writer, the reader and --verify.
//
//   <dir>/dataset.json                 DatasetInfo (below), written last; "complete": true once all shards
//   exist <dir>/shard-00000.safetensors ...  episodes [k * episodes_per_shard, (k + 1) * episodes_per_shard)
//
// Each shard holds its episodes concatenated along time (N = sum of their lengths):
//   frames        U8  (N, H, W, 3)   RGB, top row first; frame t is the observation before action t
//   actions       F32 (N, A)         the raw (clipped) action executed after frame t
//   states        F64 (N, S)         env state at frame t (exact: replaying a state reproduces the frame)
//   proprio       F32 (N, P)
//   lengths       I64 (E)            episode lengths, in order
//   episode_index I64 (E)            global episode numbers (the episode's seed is MixSeed(seed, index))
// and metadata {"format", "env", "shard", "checksum": 64-bit hash of every tensor's bytes, hex}.
#ifndef SPARSEPLAN_SIM_DATASET_FORMAT_H_
#define SPARSEPLAN_SIM_DATASET_FORMAT_H_

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace sparseplan::sim {

inline constexpr char kDatasetFormat[] = "sparseplan-sim-dataset/1";
inline constexpr char kDatasetJson[] = "dataset.json";
// Shard tensors in checksum order.
inline constexpr const char* kShardTensors[] = {"frames",  "actions", "states",
                                                "proprio", "lengths", "episode_index"};
inline constexpr uint64_t kChecksumSeed = 0xcbf29ce484222325ull;

struct ShardEntry {
  std::string file;  // relative to the dataset folder
  int64_t episodes = 0;
  int64_t steps = 0;
};

struct DatasetInfo {
  std::string env;             // registry name
  std::string variant;         // EnvOptions::variant
  std::string policy;          // "random" or "expert"
  double action_noise = 0;     // std of the Gaussian noise added to expert actions
  double expert_max_step = 0;  // the expert's largest target offset per step (0: not an expert)
  int image_size = 0;          // H = W
  int action_dim = 0;          // A
  int state_dim = 0;           // S
  int proprio_dim = 0;         // P
  double control_dt = 0;       // seconds per env step
  int64_t num_episodes = 0;
  int64_t episode_length = 0;  // steps per episode (the maximum when episodes end early)
  int64_t episodes_per_shard = 0;
  int frameskip = 5;  // env steps between consecutive training frames (reader's default)
  uint64_t seed = 0;
  bool complete = false;
  std::vector<ShardEntry> shards;
  std::vector<double> action_mean, action_std;    // (A), over all steps
  std::vector<double> proprio_mean, proprio_std;  // (P)
};

// Shard file name of shard `k`: "shard-00007.safetensors".
std::string ShardFileName(int64_t k);

// JSON encoding of DatasetInfo (the dataset.json schema).
std::string DatasetInfoToJson(const DatasetInfo& info);
// Parses dataset.json text; InvalidArgument naming the field on missing or mistyped fields.
absl::StatusOr<DatasetInfo> DatasetInfoFromJson(const std::string& text, const std::string& display_name);

// Reads / atomically writes <dir>/dataset.json.
absl::StatusOr<DatasetInfo> ReadDatasetInfo(const std::string& dir);
absl::Status WriteDatasetInfo(const std::string& dir, const DatasetInfo& info);

// The checksum stored in shard metadata: a 64-bit FNV-1a-style hash over 8-byte words, chained across
// the given buffers in order. Stable across runs and machines of the same endianness.
uint64_t ChecksumBytes(std::span<const uint8_t> bytes, uint64_t seed);
std::string ChecksumHex(uint64_t checksum);

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_DATASET_FORMAT_H_
