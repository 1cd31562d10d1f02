// DatasetReader: training windows from a simulated-trajectory dataset (layout in sim/dataset_format.h).
//
// A window is num_hist + 1 frames taken every `frameskip` env steps, starting at step t of an episode:
// frames t, t + fs, ..., t + num_hist * fs; frame k carries the fs raw actions executed after it,
// concatenated in time order (action dim innermost), as DINO-WM's action encoder expects. A window fits
// when t + (num_hist + 1) * fs <= episode length.
//
// Opening validates dataset.json and every shard's header and shapes (a corrupted or truncated shard is
// an error naming the file, never a crash); VerifyDataset additionally re-reads all data and checks
// checksums and values. Thread safety: immutable after Open; ReadWindow may be called concurrently.
#ifndef SPARSEPLAN_SIM_DATASET_READER_H_
#define SPARSEPLAN_SIM_DATASET_READER_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/io/safetensors.h"
#include "sim/dataset_format.h"
#include "sim/dataset_writer.h"

namespace sparseplan::sim {

// An opened, header-checked shard. `file` owns the mapping the views point into.
struct ShardView {
  std::unique_ptr<io::SafetensorsFile> file;
  const io::TensorView* frames = nullptr;   // U8 (N, H, W, 3)
  const io::TensorView* actions = nullptr;  // F32 (N, A)
  const io::TensorView* states = nullptr;   // F64 (N, S)
  const io::TensorView* proprio = nullptr;  // F32 (N, P)
  std::vector<int64_t> lengths;             // (E)
  std::vector<int64_t> episode_index;       // (E)
  int64_t steps = 0;                        // N
};

// Opens `path` and checks names, dtypes and shapes against `layout` and that lengths sum to N. With
// `verify_data`, also recomputes the checksum and checks that actions, states and proprio are finite.
// Errors name the file.
absl::StatusOr<ShardView> OpenShard(const std::string& path, const ShardLayout& layout, bool verify_data);

// The layout every shard of `info` must have.
ShardLayout LayoutOf(const DatasetInfo& info);

struct DatasetReaderOptions {
  int num_hist = 3;   // history frames; windows hold num_hist + 1 frames
  int frameskip = 0;  // env steps between window frames; 0: dataset.json's frameskip
  uint64_t seed = 0;  // shuffling seed
};

struct Window {
  int64_t episode = 0;          // global episode index
  int64_t start = 0;            // step of the first frame within the episode
  std::vector<uint8_t> frames;  // (F, H, W, 3), F = num_hist + 1
  std::vector<float> actions;   // (F, frameskip * A)
  std::vector<float> proprio;   // (F, P)
  std::vector<double> states;   // (F, S)
};

class DatasetReader {
 public:
  // Opens the dataset in `dir`. FailedPrecondition for an incomplete dataset (datagen still running or
  // interrupted), InvalidArgument naming the shard for a bad one or bad options.
  static absl::StatusOr<std::unique_ptr<DatasetReader>> Open(const std::string& dir,
                                                             const DatasetReaderOptions& options);

  const DatasetInfo& info() const { return info_; }
  int num_frames() const { return options_.num_hist + 1; }
  int frameskip() const { return options_.frameskip; }
  int64_t num_windows() const { return static_cast<int64_t>(windows_.size()); }

  // A permutation of [0, num_windows()) for `epoch`, a pure function of (seed, epoch).
  std::vector<int64_t> ShuffledOrder(int64_t epoch) const;

  // Copies window `index` (in unshuffled order) into `out`, reusing its buffers.
  // REQUIRES: 0 <= index < num_windows().
  void ReadWindow(int64_t index, Window* out) const;

 private:
  struct WindowRef {
    int32_t shard;
    int64_t episode;  // global index
    int64_t row;      // row of the window's first frame within the shard
    int64_t start;    // step within the episode
  };
  DatasetReader() = default;

  DatasetInfo info_;
  DatasetReaderOptions options_;
  std::vector<ShardView> shards_;
  std::vector<WindowRef> windows_;
};

// What --verify found: one line per problem, each naming the file.
struct VerifyReport {
  int64_t shards_checked = 0;
  int64_t episodes = 0;
  int64_t steps = 0;
  std::vector<std::string> problems;
};

// Re-reads dataset.json and every shard it lists, checking headers, shapes, checksums, finiteness, the
// episode numbering and the totals. Never fails on bad data: problems go into the report.
VerifyReport VerifyDataset(const std::string& dir);

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_DATASET_READER_H_
