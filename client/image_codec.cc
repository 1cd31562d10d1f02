#include "client/image_codec.h"

#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <vector>

#include "absl/strings/str_cat.h"

namespace sparseplan::client {

absl::StatusOr<ImageEncoding> ParseImageEncoding(absl::string_view name, absl::string_view field) {
  if (name == "png") return ImageEncoding::kPng;
  if (name == "jpeg" || name == "jpg") return ImageEncoding::kJpeg;
  if (name == "raw") return ImageEncoding::kRaw;
  return absl::InvalidArgumentError(
      absl::StrCat(field, ": unknown image encoding '", name, "' (expected png, jpeg or raw)"));
}

absl::StatusOr<v1::Image> EncodeImage(std::span<const uint8_t> rgb, int width, int height,
                                      ImageEncoding encoding, int jpeg_quality) {
  if (width <= 0 || height <= 0 || rgb.size() != static_cast<size_t>(width) * height * 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("image: ", rgb.size(), " bytes do not hold a ", width, "x", height, " RGB frame"));
  }
  v1::Image image;
  if (encoding == ImageEncoding::kRaw) {
    v1::RawImage* raw = image.mutable_raw();
    raw->set_width(width);
    raw->set_height(height);
    raw->set_channels(3);
    raw->set_data(rgb.data(), rgb.size());
    return image;
  }
  // OpenCV encodes BGR; the wrapper does not copy the caller's pixels.
  const cv::Mat view(height, width, CV_8UC3, const_cast<uint8_t*>(rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);
  std::vector<uint8_t> bytes;
  bool ok = false;
  if (encoding == ImageEncoding::kPng) {
    // Level 1: frames are small and flat-coloured; higher levels cost time for a few bytes.
    ok = cv::imencode(".png", bgr, bytes, {cv::IMWRITE_PNG_COMPRESSION, 1});
  } else {
    ok = cv::imencode(".jpg", bgr, bytes, {cv::IMWRITE_JPEG_QUALITY, jpeg_quality});
  }
  if (!ok) return absl::InternalError("image: OpenCV could not encode the frame");
  image.set_encoded(bytes.data(), bytes.size());
  return image;
}

absl::StatusOr<v1::Image> ReadImageFile(const std::string& path, absl::string_view field) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(field, ": cannot read '", path, "'"));
  std::stringstream ss;
  ss << in.rdbuf();
  std::string bytes = ss.str();
  const bool png = bytes.size() >= 8 && bytes.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0;
  const bool jpeg = bytes.size() >= 3 && static_cast<uint8_t>(bytes[0]) == 0xFF &&
                    static_cast<uint8_t>(bytes[1]) == 0xD8 && static_cast<uint8_t>(bytes[2]) == 0xFF;
  if (!png && !jpeg)
    return absl::InvalidArgumentError(absl::StrCat(field, ": '", path, "' is neither PNG nor JPEG"));
  v1::Image image;
  image.set_encoded(std::move(bytes));
  return image;
}

}  // namespace sparseplan::client
