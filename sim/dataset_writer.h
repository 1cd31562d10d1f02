// Writing dataset shards (layout in sim/dataset_format.h).
#ifndef SPARSEPLAN_SIM_DATASET_WRITER_H_
#define SPARSEPLAN_SIM_DATASET_WRITER_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace sparseplan::sim {

// What every shard of one dataset shares.
struct ShardLayout {
  std::string env;
  int image_size = 0;   // H = W
  int action_dim = 0;   // A
  int state_dim = 0;    // S
  int proprio_dim = 0;  // P
};

// The tensors of one shard, episodes concatenated along time; filled by the generator.
struct ShardContents {
  std::vector<uint8_t> frames;         // (N, H, W, 3)
  std::vector<float> actions;          // (N, A)
  std::vector<double> states;          // (N, S)
  std::vector<float> proprio;          // (N, P)
  std::vector<int64_t> lengths;        // (E)
  std::vector<int64_t> episode_index;  // (E)

  int64_t steps() const;  // N = sum of lengths
};

// Checks that `contents` is consistent with `layout` (buffer sizes match N = sum(lengths)), then writes
// it atomically (temporary file + rename) to `path` with its checksum. Errors name the path.
absl::Status WriteShard(const std::string& path, int64_t shard, const ShardLayout& layout,
                        const ShardContents& contents);

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_DATASET_WRITER_H_
