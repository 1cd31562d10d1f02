#include "client/episode_media.h"

#include <algorithm>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "sim/episode_viewer.h"

namespace sparseplan::client {

std::string EpisodeMediaPath(const std::string& path, int episode) {
  const size_t dot = path.find_last_of('.');
  const size_t slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash))
    return absl::StrCat(path, "-", episode);
  return absl::StrCat(path.substr(0, dot), "-", episode, path.substr(dot));
}

namespace {

// Upscales a frame to `size` (nearest neighbour keeps flat colours crisp) with the goal inset top right.
sim::Frame VideoFrame(const std::vector<uint8_t>& rgb, const std::vector<uint8_t>& goal, int from, int size) {
  cv::Mat src(from, from, CV_8UC3, const_cast<uint8_t*>(rgb.data()));
  cv::Mat dst;
  cv::resize(src, dst, cv::Size(size, size), 0, 0, cv::INTER_NEAREST);
  const int inset = size / 4;
  cv::Mat g(from, from, CV_8UC3, const_cast<uint8_t*>(goal.data()));
  cv::Mat small;
  cv::resize(g, small, cv::Size(inset, inset), 0, 0, cv::INTER_AREA);
  const int x = size - inset - 2, y = 2;
  cv::rectangle(dst, cv::Rect(x - 1, y - 1, inset + 2, inset + 2), cv::Scalar(255, 255, 255), 1);
  small.copyTo(dst(cv::Rect(x, y, inset, inset)));
  return sim::Frame(dst.data, dst.data + static_cast<size_t>(size) * size * 3);
}

}  // namespace

absl::Status WriteEpisodeMedia(const std::string& path, const std::vector<std::vector<uint8_t>>& frames,
                               const std::vector<uint8_t>& goal, int from, int size, double fps) {
  std::vector<sim::Frame> out;
  std::vector<int> steps;
  const bool sheet = !absl::EndsWith(path, ".mp4");
  const int every = sheet ? std::max<int>(1, static_cast<int>((frames.size() + 15) / 16)) : 1;
  for (size_t i = 0; i < frames.size(); i += every) {
    out.push_back(VideoFrame(frames[i], goal, from, size));
    steps.push_back(static_cast<int>(i));
  }
  if (!sheet) return sim::WriteVideo(out, size, fps, path);
  return sim::WriteContactSheet(out, steps, size, path);
}

}  // namespace sparseplan::client
