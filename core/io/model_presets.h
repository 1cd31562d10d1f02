// Named architectures: the DINO-WM scale used by benchmarks and the small scale of the embedded models.
#ifndef SPARSEPLAN_CORE_IO_MODEL_PRESETS_H_
#define SPARSEPLAN_CORE_IO_MODEL_PRESETS_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/io/model_config.h"

namespace sparseplan::io {

// DINO-WM's PushT/PointMaze world model: ViT-S/16 at 224 (P = 196, E = 384), predictor width 404,
// depth 6, 16 heads x 64, MLP 2048, num_hist 3, frameskip 5, 2-d actions, 4-d proprio.
// encoder_depth lets benchmarks that time only the predictor skip the 12 encoder blocks.
ModelConfig DinoWmConfig(int encoder_depth = 12);

// The embedded default scale: 64 px frames, 8 px patches (P = 64), E = 64, predictor depth 3,
// 4 heads x 32, MLP 256.
ModelConfig SmallConfig();

// "dinowm" or "small"; InvalidArgument otherwise.
absl::StatusOr<ModelConfig> PresetConfig(const std::string& name);
std::vector<std::string> PresetNames();

}  // namespace sparseplan::io

#endif  // SPARSEPLAN_CORE_IO_MODEL_PRESETS_H_
