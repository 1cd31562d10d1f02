#include "core/model/preprocess.h"

#include <vector>

#include "absl/strings/str_cat.h"
#include "core/ops/interpolate.h"

namespace sparseplan {

absl::Status PreprocessFrame(const io::EncoderConfig& config, const ImageView& frame, float* out) {
  constexpr int kMaxSide = 8192;
  if (frame.data == nullptr) return absl::InvalidArgumentError("frame: no pixel data");
  if (frame.channels != 3) {
    return absl::InvalidArgumentError(absl::StrCat("frame: channels must be 3 (RGB), got ", frame.channels));
  }
  if (frame.height <= 0 || frame.width <= 0 || frame.height > kMaxSide || frame.width > kMaxSide) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame: size ", frame.width, "x", frame.height, " outside 1..", kMaxSide));
  }
  const int64_t stride = frame.row_stride == 0 ? static_cast<int64_t>(frame.width) * 3 : frame.row_stride;
  if (stride < static_cast<int64_t>(frame.width) * 3) {
    return absl::InvalidArgumentError("frame: row_stride smaller than width * 3");
  }
  const int S = config.image_size;
  const bool resize = frame.height != S || frame.width != S;
  std::vector<float> planar;
  float* dst = out;
  if (resize) {
    planar.resize(static_cast<size_t>(3) * frame.height * frame.width);
    dst = planar.data();
  }
  const int64_t plane = static_cast<int64_t>(frame.height) * frame.width;
  for (int c = 0; c < 3; ++c) {
    const float scale = 1.0f / (255.0f * config.pixel_std[c]);
    const float shift = config.pixel_mean[c] / config.pixel_std[c];
    for (int y = 0; y < frame.height; ++y) {
      const uint8_t* row = frame.data + y * stride;
      float* d = dst + c * plane + static_cast<int64_t>(y) * frame.width;
      for (int x = 0; x < frame.width; ++x) d[x] = static_cast<float>(row[x * 3 + c]) * scale - shift;
    }
  }
  if (resize) BilinearResizeCHW(planar.data(), 3, frame.height, frame.width, out, S, S);
  return absl::OkStatus();
}

}  // namespace sparseplan
