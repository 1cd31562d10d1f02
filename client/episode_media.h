// Episode videos for sparseplan-robot --video: the robot's frames upscaled, with the goal inset, as an MP4
// or a PNG contact sheet (through sim/episode_viewer.h).
#ifndef SPARSEPLAN_CLIENT_EPISODE_MEDIA_H_
#define SPARSEPLAN_CLIENT_EPISODE_MEDIA_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace sparseplan::client {

// "dir/ep.mp4" -> "dir/ep-3.mp4" (no extension: "dir/ep-3").
std::string EpisodeMediaPath(const std::string& path, int episode);

// Writes `frames` ((from, from, 3) RGB each) with `goal` inset top right at `size` pixels: an MP4 at `fps`
// for a .mp4 path, otherwise a contact sheet of at most 16 frames (any format OpenCV writes).
absl::Status WriteEpisodeMedia(const std::string& path, const std::vector<std::vector<uint8_t>>& frames,
                               const std::vector<uint8_t>& goal, int from, int size, double fps);

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_EPISODE_MEDIA_H_
