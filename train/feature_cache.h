// FeatureCache: a dataset encoded once by the frozen encoder, the predictor's training data.
//
// File (safetensors): visual F16 (N, P, E) patch tokens after the final norm; cls F32 (N, E); proprio F32
// (N, Pd) and actions F32 (N, A), raw; lengths I64 (episodes); metadata "dataset" (the first dataset's
// dataset.json text), "datasets" (a JSON array of every cached dataset's, in order), "encoder" (the encoder
// run's encoder.json text), "format" = "sparseplan.feature-cache/1".
#ifndef SPARSEPLAN_TRAIN_FEATURE_CACHE_H_
#define SPARSEPLAN_TRAIN_FEATURE_CACHE_H_

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/io/model_config.h"
#include "sim/dataset_format.h"

namespace sparseplan::train {

inline constexpr char kFeatureCacheFormat[] = "sparseplan.feature-cache/1";

struct FeatureCache {
  sim::DatasetInfo dataset;
  io::ModelConfig encoder_config;  // the encoder run's config (encoder part + dataset statistics)
  torch::Tensor visual;            // (N, P, E) float16 as the file stores it (GatherWindows: float32)
  torch::Tensor cls;               // (N, E)
  torch::Tensor proprio;           // (N, Pd) raw
  torch::Tensor actions;           // (N, A) raw
  std::vector<int64_t> lengths;    // episode lengths, summing to N
};

// Encodes every frame of the datasets in `dataset_dirs` (their episodes concatenated in that order, so the
// last dataset's last episodes are the trainer's held-out ones) with the encoder in `encoder_dir`
// (encoder.json + encoder.safetensors, as TrainEncoder writes them) in batches, and writes the cache to
// `out_path`. The datasets must share env, layout, frame size, frameskip and dims (InvalidArgument naming
// the one that differs); the model's normalization statistics stay the encoder run's.
absl::Status BuildFeatureCache(const std::vector<std::string>& dataset_dirs, const std::string& encoder_dir,
                               const std::string& out_path, int batch);

// Loads a cache; errors name the file and the problem (wrong format, inconsistent shapes).
absl::StatusOr<FeatureCache> LoadFeatureCache(const std::string& path);

// Reads an encoder run (its config and "encoder.*" tensors) into a store.
absl::Status LoadEncoderRun(const std::string& encoder_dir, io::ModelConfig* config, class ParamStore* store);

// Training windows over cached episodes: window w is num_hist + 1 frames every `frameskip` steps starting
// at row starts[w]; it fits when start + (num_hist + 1) * frameskip <= episode length, so each frame has its
// frameskip following actions. Episodes [first_episode, last_episode) only.
struct WindowIndex {
  std::vector<int64_t> starts;  // global rows
  int num_hist = 3, frameskip = 5;
};
WindowIndex MakeWindowIndex(const std::vector<int64_t>& lengths, int num_hist, int frameskip,
                            int64_t first_episode, int64_t last_episode);

// A batch of windows `rows` (B global start rows): visual (B, F, S, E) (S = P, or 1 with `cls`), proprio
// (B, F, Pd) and step actions (B, F, fs * A), normalized with the config's statistics; F = num_hist + 1.
struct WindowBatch {
  torch::Tensor visual, proprio, actions;
};
WindowBatch GatherWindows(const FeatureCache& cache, const io::ModelConfig& config,
                          const std::vector<int64_t>& rows, int num_hist, int frameskip, bool cls);

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_FEATURE_CACHE_H_
