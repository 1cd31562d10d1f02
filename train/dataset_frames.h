// DatasetFrames: random access to every frame of a simulated dataset (sim/dataset_format.h), in global
// order: episode by episode, shard by shard. The trainer's view of the data: encoder pre-training samples
// single frames, the feature cache encodes them all in order.
#ifndef SPARSEPLAN_TRAIN_DATASET_FRAMES_H_
#define SPARSEPLAN_TRAIN_DATASET_FRAMES_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "sim/dataset_reader.h"

namespace sparseplan::train {

class DatasetFrames {
 public:
  // Opens and header-checks every shard. FailedPrecondition for an incomplete dataset; errors name the file.
  static absl::StatusOr<DatasetFrames> Open(const std::string& dir);

  const sim::DatasetInfo& info() const { return info_; }
  int64_t num_frames() const { return static_cast<int64_t>(refs_.size()); }  // N
  int image_size() const { return info_.image_size; }
  // Episode lengths in global order (they sum to N).
  const std::vector<int64_t>& lengths() const { return lengths_; }

  // (H, W, 3) uint8 of global frame i. REQUIRES: 0 <= i < N.
  const uint8_t* frame(int64_t i) const;
  // (A) raw action after frame i; (P) proprio of frame i.
  const float* action(int64_t i) const;
  const float* proprio(int64_t i) const;

 private:
  struct Ref {
    int32_t shard;
    int64_t row;
  };
  sim::DatasetInfo info_;
  std::vector<std::shared_ptr<sim::ShardView>> shards_;
  std::vector<Ref> refs_;
  std::vector<int64_t> lengths_;
};

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_DATASET_FRAMES_H_
