#include "sim/dataset_reader.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <numeric>

#include "absl/strings/str_cat.h"
#include "core/ops/rng.h"
#include "sim/random.h"

namespace sparseplan::sim {
namespace {

absl::Status Bad(const std::string& path, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(path, ": ", what));
}

// Finds `name` and checks its dtype and shape (-1 matches any size).
absl::StatusOr<const io::TensorView*> Expect(const io::SafetensorsFile& file, const char* name,
                                             io::DType dtype, const std::vector<int64_t>& shape) {
  const io::TensorView* t = file.Find(name);
  if (t == nullptr) return Bad(file.path(), absl::StrCat("missing tensor '", name, "'"));
  if (t->dtype != dtype) {
    return Bad(file.path(), absl::StrCat("tensor '", name, "' is ", io::DTypeName(t->dtype), ", expected ",
                                         io::DTypeName(dtype)));
  }
  bool ok = t->shape.size() == shape.size();
  for (size_t i = 0; ok && i < shape.size(); ++i) ok = shape[i] < 0 || shape[i] == t->shape[i];
  if (!ok) return Bad(file.path(), absl::StrCat("tensor '", name, "' has an unexpected shape"));
  return t;
}

template <typename T>
bool AllFinite(const io::TensorView& t) {
  const size_t n = t.bytes.size() / sizeof(T);
  for (size_t i = 0; i < n; ++i) {
    T v;
    std::memcpy(&v, t.bytes.data() + i * sizeof(T), sizeof(T));
    if (!std::isfinite(v)) return false;
  }
  return true;
}

std::vector<int64_t> ToInts(const io::TensorView& t) {
  std::vector<int64_t> v(t.NumElements());
  std::memcpy(v.data(), t.bytes.data(), v.size() * sizeof(int64_t));
  return v;
}

}  // namespace

ShardLayout LayoutOf(const DatasetInfo& info) {
  return ShardLayout{info.env, info.image_size, info.action_dim, info.state_dim, info.proprio_dim};
}

absl::StatusOr<ShardView> OpenShard(const std::string& path, const ShardLayout& layout, bool verify_data) {
  absl::StatusOr<std::unique_ptr<io::SafetensorsFile>> file = io::SafetensorsFile::Open(path);
  if (!file.ok()) return Bad(path, std::string(file.status().message()));
  ShardView v;
  v.file = *std::move(file);
  const io::SafetensorsFile& f = *v.file;
  auto meta = f.metadata().find("format");
  if (meta == f.metadata().end() || meta->second != kDatasetFormat) return Bad(path, "not a dataset shard");
  auto env = f.metadata().find("env");
  if (env == f.metadata().end() || env->second != layout.env) return Bad(path, "shard of another env");

  absl::StatusOr<const io::TensorView*> lengths = Expect(f, "lengths", io::DType::kI64, {-1});
  if (!lengths.ok()) return lengths.status();
  absl::StatusOr<const io::TensorView*> index =
      Expect(f, "episode_index", io::DType::kI64, {(*lengths)->shape[0]});
  if (!index.ok()) return index.status();
  v.lengths = ToInts(**lengths);
  v.episode_index = ToInts(**index);
  for (int64_t len : v.lengths) {
    if (len < 0) return Bad(path, "negative episode length");
    v.steps += len;
  }
  const int64_t n = v.steps;
  absl::StatusOr<const io::TensorView*> frames =
      Expect(f, "frames", io::DType::kU8, {n, layout.image_size, layout.image_size, 3});
  if (!frames.ok()) return frames.status();
  absl::StatusOr<const io::TensorView*> actions =
      Expect(f, "actions", io::DType::kF32, {n, layout.action_dim});
  if (!actions.ok()) return actions.status();
  absl::StatusOr<const io::TensorView*> states = Expect(f, "states", io::DType::kF64, {n, layout.state_dim});
  if (!states.ok()) return states.status();
  absl::StatusOr<const io::TensorView*> proprio =
      Expect(f, "proprio", io::DType::kF32, {n, layout.proprio_dim});
  if (!proprio.ok()) return proprio.status();
  v.frames = *frames;
  v.actions = *actions;
  v.states = *states;
  v.proprio = *proprio;

  if (verify_data) {
    auto stored = f.metadata().find("checksum");
    if (stored == f.metadata().end()) return Bad(path, "no checksum in the metadata");
    uint64_t checksum = kChecksumSeed;
    for (const char* name : kShardTensors) checksum = ChecksumBytes(f.Find(name)->bytes, checksum);
    if (ChecksumHex(checksum) != stored->second) return Bad(path, "checksum mismatch (corrupted data)");
    if (!AllFinite<float>(*v.actions)) return Bad(path, "non-finite actions");
    if (!AllFinite<double>(*v.states)) return Bad(path, "non-finite states");
    if (!AllFinite<float>(*v.proprio)) return Bad(path, "non-finite proprio");
  }
  return v;
}

absl::StatusOr<std::unique_ptr<DatasetReader>> DatasetReader::Open(const std::string& dir,
                                                                   const DatasetReaderOptions& options) {
  absl::StatusOr<DatasetInfo> info = ReadDatasetInfo(dir);
  if (!info.ok()) return info.status();
  if (!info->complete) {
    return absl::FailedPreconditionError(
        absl::StrCat(dir, ": dataset is incomplete (rerun datagen to resume)"));
  }
  if (options.num_hist < 0) return absl::InvalidArgumentError("num_hist must be >= 0");
  if (options.frameskip < 0) return absl::InvalidArgumentError("frameskip must be >= 0");
  std::unique_ptr<DatasetReader> reader(new DatasetReader());
  reader->info_ = *std::move(info);
  reader->options_ = options;
  if (reader->options_.frameskip == 0) reader->options_.frameskip = reader->info_.frameskip;
  const int64_t fs = reader->options_.frameskip;
  const int64_t span = (options.num_hist + 1) * fs;
  const ShardLayout layout = LayoutOf(reader->info_);
  for (const ShardEntry& entry : reader->info_.shards) {
    absl::StatusOr<ShardView> shard = OpenShard(dir + "/" + entry.file, layout, /*verify_data=*/false);
    if (!shard.ok()) return shard.status();
    if (shard->steps != entry.steps || static_cast<int64_t>(shard->lengths.size()) != entry.episodes) {
      return Bad(dir + "/" + entry.file, "episode or step count differs from dataset.json");
    }
    const int32_t s = static_cast<int32_t>(reader->shards_.size());
    int64_t row = 0;
    for (size_t e = 0; e < shard->lengths.size(); ++e) {
      for (int64_t t = 0; t + span <= shard->lengths[e]; ++t) {
        reader->windows_.push_back({s, shard->episode_index[e], row + t, t});
      }
      row += shard->lengths[e];
    }
    reader->shards_.push_back(*std::move(shard));
  }
  return reader;
}

std::vector<int64_t> DatasetReader::ShuffledOrder(int64_t epoch) const {
  std::vector<int64_t> order(windows_.size());
  std::iota(order.begin(), order.end(), int64_t{0});
  Rng rng(MixSeed(options_.seed, static_cast<uint64_t>(epoch)));
  for (size_t i = order.size(); i > 1; --i)
    std::swap(order[i - 1], order[rng.UniformInt(i)]);  // Fisher-Yates
  return order;
}

void DatasetReader::ReadWindow(int64_t index, Window* out) const {
  const WindowRef& w = windows_[index];
  const ShardView& shard = shards_[w.shard];
  const int frames = num_frames();
  const int64_t fs = options_.frameskip;
  const size_t frame_bytes = static_cast<size_t>(info_.image_size) * info_.image_size * 3;
  const int a = info_.action_dim, p = info_.proprio_dim, s = info_.state_dim;
  out->episode = w.episode;
  out->start = w.start;
  out->frames.resize(frames * frame_bytes);
  out->actions.resize(static_cast<size_t>(frames) * fs * a);
  out->proprio.resize(static_cast<size_t>(frames) * p);
  out->states.resize(static_cast<size_t>(frames) * s);
  for (int k = 0; k < frames; ++k) {
    const int64_t row = w.row + k * fs;
    std::memcpy(out->frames.data() + k * frame_bytes, shard.frames->bytes.data() + row * frame_bytes,
                frame_bytes);
    // The fs actions after frame k are rows [row, row + fs): contiguous, so one copy stacks them.
    std::memcpy(out->actions.data() + k * fs * a, shard.actions->bytes.data() + row * a * sizeof(float),
                fs * a * sizeof(float));
    std::memcpy(out->proprio.data() + k * p, shard.proprio->bytes.data() + row * p * sizeof(float),
                p * sizeof(float));
    std::memcpy(out->states.data() + k * s, shard.states->bytes.data() + row * s * sizeof(double),
                s * sizeof(double));
  }
}

VerifyReport VerifyDataset(const std::string& dir) {
  VerifyReport report;
  absl::StatusOr<DatasetInfo> info = ReadDatasetInfo(dir);
  if (!info.ok()) {
    report.problems.push_back(std::string(info.status().message()));
    return report;
  }
  if (!info->complete) report.problems.push_back(dir + "/dataset.json: dataset is incomplete");
  const ShardLayout layout = LayoutOf(*info);
  int64_t next_episode = 0;
  for (size_t k = 0; k < info->shards.size(); ++k) {
    const ShardEntry& entry = info->shards[k];
    const std::string path = dir + "/" + entry.file;
    absl::StatusOr<ShardView> shard = OpenShard(path, layout, /*verify_data=*/true);
    ++report.shards_checked;
    const int64_t first = next_episode;
    next_episode += entry.episodes;
    if (!shard.ok()) {
      report.problems.push_back(std::string(shard.status().message()));
      continue;
    }
    if (shard->steps != entry.steps || static_cast<int64_t>(shard->lengths.size()) != entry.episodes) {
      report.problems.push_back(path + ": episode or step count differs from dataset.json");
      continue;
    }
    for (int64_t e = 0; e < entry.episodes; ++e) {
      if (shard->episode_index[e] != first + e) {
        report.problems.push_back(absl::StrCat(path, ": episode ", e, " is numbered ",
                                               shard->episode_index[e], ", expected ", first + e));
        break;
      }
      if (shard->lengths[e] > info->episode_length) {
        report.problems.push_back(
            absl::StrCat(path, ": episode ", first + e, " is longer than episode_length"));
        break;
      }
    }
    report.episodes += entry.episodes;
    report.steps += shard->steps;
  }
  if (info->complete && next_episode != info->num_episodes) {
    report.problems.push_back(absl::StrCat(dir, "/dataset.json: shards hold ", next_episode,
                                           " episodes, expected ", info->num_episodes));
  }
  return report;
}

}  // namespace sparseplan::sim
