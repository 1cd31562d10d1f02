// Request decoding and validation: protobuf messages -> engine inputs, with errors that name the field.
// Everything a client sends passes through here before it can reach the engine.
#ifndef SPARSEPLAN_SERVER_REQUEST_DECODER_H_
#define SPARSEPLAN_SERVER_REQUEST_DECODER_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/imagine/selectors.h"
#include "core/model/world_model.h"
#include "core/plan/cem.h"
#include "sparseplan/v1/planner.pb.h"
#include "sparseplan/v1/types.pb.h"

namespace sparseplan::server {

struct DecodeLimits {
  int64_t max_image_bytes = 16 << 20;  // encoded or raw
  int max_image_side = 4096;
  int max_candidates = 1024;
};

// An RGB frame at the model's image_size, ready for the encoder.
struct DecodedImage {
  std::vector<uint8_t> pixels;  // (image_size, image_size, 3)
  int size = 0;
};

// Reads the width and height from a PNG (IHDR) or JPEG (first start-of-frame) header without decoding.
// False for anything else or a malformed header.
bool ReadEncodedImageSize(const std::string& bytes, int* width, int* height);

// Decodes PNG/JPEG or raw pixels and resizes to `image_size` (area interpolation when shrinking).
// `field` prefixes error messages ("goal.image: ...").
absl::StatusOr<DecodedImage> DecodeImage(const v1::Image& image, int image_size, const DecodeLimits& limits,
                                         const std::string& field);

// The largest accepted |normalized proprio| (standard deviations from the model's training mean).
inline constexpr float kMaxNormalizedProprio = 1e4f;

// Raw proprio of exactly the model's dim, finite and within kMaxNormalizedProprio -> normalized;
// InvalidArgument naming `field` otherwise (also for an empty array: every model takes proprio).
absl::StatusOr<std::vector<float>> DecodeProprio(const WorldModel& model,
                                                 const google::protobuf::RepeatedField<float>& raw,
                                                 const std::string& field);

// A FloatArray with the given rank; checks values.size() == product(shape), dims > 0, finite values.
absl::Status CheckFloatArray(const v1::FloatArray& array, int rank, const std::string& field);

// Raw actions (rows, A) within the model's raw bounds -> normalized, stacked as step actions when
// rows is a multiple of frameskip. `field` names the array.
absl::StatusOr<std::vector<float>> DecodeActions(const WorldModel& model, const v1::FloatArray& actions,
                                                 int64_t expected_rows, const std::string& field);

// Candidates (K, H * frameskip, A) raw -> normalized (K, H, fs*A). Sets *K and *H.
absl::StatusOr<std::vector<float>> DecodeCandidates(const WorldModel& model, const v1::FloatArray& candidates,
                                                    const DecodeLimits& limits, int* K, int* H);

// Planning settings with defaults applied and ranges checked.
struct DecodedSettings {
  bool has_drop_ratio = false;
  float drop_ratio = 0.5f;
  bool has_budget = false;
  double latency_budget_ms = 0;
  SelectorKind selector = SelectorKind::kRandom;
  uint64_t seed = 0;
  CemOptions cem;
  bool warm_start = false;
  int execute_steps = 0;
  float alpha = -1.0f;  // < 0: the model's
};
absl::StatusOr<DecodedSettings> DecodeSettings(const v1::PlanningSettings& settings);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_REQUEST_DECODER_H_
