// Export of trained parameters to the engine's model bundle (docs/BUNDLE.md), and the way back.
#ifndef SPARSEPLAN_TRAIN_BUNDLE_EXPORT_H_
#define SPARSEPLAN_TRAIN_BUNDLE_EXPORT_H_

#include <string>

#include "absl/status/status.h"
#include "core/io/model_config.h"
#include "train/param_store.h"

namespace sparseplan::train {

// The bundle's tensor prefixes; parameters under other prefixes (the MAE decoder) are not exported.
inline constexpr const char* kBundlePrefixes[] = {"encoder.", "predictor.", "action_encoder.",
                                                  "proprio_encoder."};

// Writes `dir`/model.json and `dir`/weights.safetensors (F32), then loads the result with the engine's
// LoadModelBundle, so a bundle that the engine would reject is an error here, not later.
absl::Status ExportBundle(const ParamStore& store, const io::ModelConfig& config, const std::string& dir);

// Reads a bundle's config and tensors into an empty store (every tensor under the bundle prefixes).
absl::Status LoadBundleParams(const std::string& dir, io::ModelConfig* config, ParamStore* store);

// Reads / writes a text file whole.
absl::StatusOr<std::string> ReadTextFile(const std::string& path);
absl::Status WriteTextFile(const std::string& path, const std::string& text);

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_BUNDLE_EXPORT_H_
