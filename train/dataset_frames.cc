#include "train/dataset_frames.h"

#include <memory>

#include "absl/strings/str_cat.h"

namespace sparseplan::train {

absl::StatusOr<DatasetFrames> DatasetFrames::Open(const std::string& dir) {
  auto info = sim::ReadDatasetInfo(dir);
  if (!info.ok()) return info.status();
  if (!info->complete) {
    return absl::FailedPreconditionError(absl::StrCat(
        dir, ": dataset is incomplete (datagen still running or interrupted; rerun it to finish)"));
  }
  DatasetFrames out;
  out.info_ = *info;
  const sim::ShardLayout layout = sim::LayoutOf(*info);
  for (size_t k = 0; k < info->shards.size(); ++k) {
    auto shard = sim::OpenShard(dir + "/" + info->shards[k].file, layout, /*verify_data=*/false);
    if (!shard.ok()) return shard.status();
    auto view = std::make_shared<sim::ShardView>(std::move(*shard));
    for (int64_t r = 0; r < view->steps; ++r) out.refs_.push_back({static_cast<int32_t>(k), r});
    out.lengths_.insert(out.lengths_.end(), view->lengths.begin(), view->lengths.end());
    out.shards_.push_back(std::move(view));
  }
  if (out.refs_.empty()) return absl::InvalidArgumentError(absl::StrCat(dir, ": dataset has no frames"));
  return out;
}

const uint8_t* DatasetFrames::frame(int64_t i) const {
  const Ref& r = refs_[i];
  const size_t bytes = static_cast<size_t>(info_.image_size) * info_.image_size * 3;
  return shards_[r.shard]->frames->bytes.data() + static_cast<size_t>(r.row) * bytes;
}

const float* DatasetFrames::action(int64_t i) const {
  const Ref& r = refs_[i];
  return reinterpret_cast<const float*>(shards_[r.shard]->actions->bytes.data()) + r.row * info_.action_dim;
}

const float* DatasetFrames::proprio(int64_t i) const {
  const Ref& r = refs_[i];
  return reinterpret_cast<const float*>(shards_[r.shard]->proprio->bytes.data()) + r.row * info_.proprio_dim;
}

}  // namespace sparseplan::train
