#include "sim/dataset_writer.h"

#include <numeric>

#include "absl/strings/str_cat.h"
#include "core/io/safetensors.h"
#include "sim/dataset_format.h"

namespace sparseplan::sim {

int64_t ShardContents::steps() const { return std::accumulate(lengths.begin(), lengths.end(), int64_t{0}); }

absl::Status WriteShard(const std::string& path, int64_t shard, const ShardLayout& layout,
                        const ShardContents& c) {
  const int64_t n = c.steps();
  const int64_t e = static_cast<int64_t>(c.lengths.size());
  const int64_t hw3 = static_cast<int64_t>(layout.image_size) * layout.image_size * 3;
  if (static_cast<int64_t>(c.frames.size()) != n * hw3 ||
      static_cast<int64_t>(c.actions.size()) != n * layout.action_dim ||
      static_cast<int64_t>(c.states.size()) != n * layout.state_dim ||
      static_cast<int64_t>(c.proprio.size()) != n * layout.proprio_dim ||
      static_cast<int64_t>(c.episode_index.size()) != e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": shard buffers do not match ", n, " steps"));
  }
  using io::DType;
  const std::vector<io::TensorToWrite> tensors = {
      {"frames", DType::kU8, {n, layout.image_size, layout.image_size, 3}, c.frames.data()},
      {"actions", DType::kF32, {n, layout.action_dim}, c.actions.data()},
      {"states", DType::kF64, {n, layout.state_dim}, c.states.data()},
      {"proprio", DType::kF32, {n, layout.proprio_dim}, c.proprio.data()},
      {"lengths", DType::kI64, {e}, c.lengths.data()},
      {"episode_index", DType::kI64, {e}, c.episode_index.data()},
  };
  uint64_t checksum = kChecksumSeed;  // tensors are listed in kShardTensors order
  for (const io::TensorToWrite& t : tensors) {
    int64_t count = 1;
    for (int64_t d : t.shape) count *= d;
    const size_t bytes = static_cast<size_t>(count) * io::DTypeSize(t.dtype);
    checksum = ChecksumBytes({static_cast<const uint8_t*>(t.data), bytes}, checksum);
  }
  const std::map<std::string, std::string> metadata = {{"format", kDatasetFormat},
                                                       {"env", layout.env},
                                                       {"shard", std::to_string(shard)},
                                                       {"checksum", ChecksumHex(checksum)}};
  return io::WriteSafetensors(path, tensors, metadata);
}

}  // namespace sparseplan::sim
