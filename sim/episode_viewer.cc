#include "sim/episode_viewer.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "opencv2/videoio.hpp"

namespace sparseplan::sim {
namespace {

absl::Status CheckFrames(const std::vector<Frame>& frames, int size) {
  if (frames.empty()) return absl::InvalidArgumentError("no frames");
  if (size <= 0) return absl::InvalidArgumentError("frame size must be positive");
  for (size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].size() != static_cast<size_t>(size) * size * 3) {
      return absl::InvalidArgumentError(
          absl::StrCat("frame ", i, " has ", frames[i].size(), " bytes, expected ", size * size * 3));
    }
  }
  return absl::OkStatus();
}

// OpenCV wants BGR.
cv::Mat ToBgr(const Frame& frame, int size) {
  cv::Mat rgb(size, size, CV_8UC3, const_cast<uint8_t*>(frame.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

}  // namespace

absl::Status WriteContactSheet(const std::vector<Frame>& frames, const std::vector<int>& steps, int size,
                               const std::string& path, const ContactSheetOptions& options) {
  if (absl::Status s = CheckFrames(frames, size); !s.ok()) return s;
  if (steps.size() != frames.size()) return absl::InvalidArgumentError("steps and frames differ in length");
  const int n = static_cast<int>(frames.size());
  const int cols = std::clamp(options.columns, 1, n);
  const int rows = (n + cols - 1) / cols;
  const int gap = std::max(0, options.gap);
  cv::Mat sheet(rows * size + (rows - 1) * gap, cols * size + (cols - 1) * gap, CV_8UC3,
                cv::Scalar(255, 255, 255));
  for (int i = 0; i < n; ++i) {
    cv::Mat tile = ToBgr(frames[i], size);
    if (options.label && size >= 48) {
      const double scale = size / 224.0 * 0.6;
      cv::putText(tile, absl::StrCat("t=", steps[i]), cv::Point(4, 4 + static_cast<int>(22 * scale / 0.6)),
                  cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    }
    tile.copyTo(sheet(cv::Rect((i % cols) * (size + gap), (i / cols) * (size + gap), size, size)));
  }
  try {
    if (!cv::imwrite(path, sheet))
      return absl::InternalError(absl::StrCat(path, ": OpenCV could not write the image"));
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", e.what()));
  }
  return absl::OkStatus();
}

absl::Status WriteVideo(const std::vector<Frame>& frames, int size, double fps, const std::string& path) {
  if (absl::Status s = CheckFrames(frames, size); !s.ok()) return s;
  if (fps <= 0) return absl::InvalidArgumentError("fps must be positive");
  cv::VideoWriter writer;
  try {
    writer.open(path, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), fps, cv::Size(size, size), true);
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat(path, ": ", e.what()));
  }
  if (!writer.isOpened())
    return absl::InternalError(absl::StrCat(path, ": OpenCV has no mp4v encoder for this file"));
  for (const Frame& frame : frames) writer.write(ToBgr(frame, size));
  writer.release();
  return absl::OkStatus();
}

}  // namespace sparseplan::sim
