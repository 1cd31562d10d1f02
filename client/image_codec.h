// Image encoding for observations and goals: RGB frames -> v1::Image (PNG, JPEG or raw pixels), and
// image files read as they are (the server decodes PNG and JPEG itself).
#ifndef SPARSEPLAN_CLIENT_IMAGE_CODEC_H_
#define SPARSEPLAN_CLIENT_IMAGE_CODEC_H_

#include <cstdint>
#include <span>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "sparseplan/v1/types.pb.h"

namespace sparseplan::client {

enum class ImageEncoding {
  kPng,   // lossless (the default): what the robot saw, exactly, at a fraction of the raw size
  kJpeg,  // smaller, lossy
  kRaw,   // uncompressed RGB bytes
};

// "png", "jpeg" (or "jpg"), "raw"; InvalidArgument naming `field` otherwise.
absl::StatusOr<ImageEncoding> ParseImageEncoding(absl::string_view name,
                                                 absl::string_view field = "image_encoding");

// Encodes an (height, width, 3) RGB frame, top row first. InvalidArgument when rgb.size() does not
// match the dimensions; Internal when OpenCV fails to encode. jpeg_quality in [1, 100].
absl::StatusOr<v1::Image> EncodeImage(std::span<const uint8_t> rgb, int width, int height,
                                      ImageEncoding encoding, int jpeg_quality = 90);

// Reads a PNG or JPEG file into an Image carrying its bytes unchanged. `field` names the flag or field in
// errors (NotFound for a missing file, InvalidArgument for a file that is neither PNG nor JPEG).
absl::StatusOr<v1::Image> ReadImageFile(const std::string& path, absl::string_view field);

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_IMAGE_CODEC_H_
