// Episode viewer output: a PNG contact sheet or an MP4 of a sequence of RGB frames (OpenCV).
#ifndef SPARSEPLAN_SIM_EPISODE_VIEWER_H_
#define SPARSEPLAN_SIM_EPISODE_VIEWER_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace sparseplan::sim {

// One RGB frame, (size, size, 3), top row first.
using Frame = std::vector<uint8_t>;

struct ContactSheetOptions {
  int columns = 4;    // frames per row
  int gap = 4;        // pixels of white between frames
  bool label = true;  // print each frame's step number in its corner
};

// Writes `frames` (with their step numbers `steps`, same length) as a grid image to `path` (any format
// OpenCV writes; PNG for the docs). InvalidArgument for empty input or mismatched sizes.
absl::Status WriteContactSheet(const std::vector<Frame>& frames, const std::vector<int>& steps, int size,
                               const std::string& path, const ContactSheetOptions& options = {});

// Writes `frames` as a video (MP4 with the mp4v codec for a .mp4 path) at `fps`. Errors when OpenCV has
// no encoder for the container.
absl::Status WriteVideo(const std::vector<Frame>& frames, int size, double fps, const std::string& path);

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_EPISODE_VIEWER_H_
