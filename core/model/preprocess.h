// Frame preprocessing: uint8 HWC RGB -> normalized planar float at the encoder's resolution.
#ifndef SPARSEPLAN_CORE_MODEL_PREPROCESS_H_
#define SPARSEPLAN_CORE_MODEL_PREPROCESS_H_

#include <cstdint>

#include "absl/status/status.h"
#include "core/io/model_config.h"

namespace sparseplan {

// A borrowed RGB frame; rows of `width * 3` bytes, `row_stride` bytes apart.
struct ImageView {
  const uint8_t* data = nullptr;
  int height = 0;
  int width = 0;
  int channels = 3;
  int64_t row_stride = 0;  // 0 means width * channels
};

// Writes (3, image_size, image_size) floats: x/255, (x - mean)/std per channel, then bilinear resize
// (align_corners=False) when the frame is not image_size square. InvalidArgument names the problem
// (null data, non-positive size, channels != 3, frame larger than 8192 px a side).
absl::Status PreprocessFrame(const io::EncoderConfig& config, const ImageView& frame, float* out);

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_MODEL_PREPROCESS_H_
