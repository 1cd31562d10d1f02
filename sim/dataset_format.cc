#include "sim/dataset_format.h"

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "nlohmann/json.hpp"

namespace sparseplan::sim {

using Json = nlohmann::json;

std::string ShardFileName(int64_t k) { return absl::StrFormat("shard-%05d.safetensors", k); }

std::string DatasetInfoToJson(const DatasetInfo& info) {
  Json shards = Json::array();
  for (const ShardEntry& s : info.shards) {
    shards.push_back({{"file", s.file}, {"episodes", s.episodes}, {"steps", s.steps}});
  }
  Json j = {{"format", kDatasetFormat},
            {"env", info.env},
            {"variant", info.variant},
            {"policy", info.policy},
            {"action_noise", info.action_noise},
            {"expert_max_step", info.expert_max_step},
            {"image_size", info.image_size},
            {"action_dim", info.action_dim},
            {"state_dim", info.state_dim},
            {"proprio_dim", info.proprio_dim},
            {"control_dt", info.control_dt},
            {"num_episodes", info.num_episodes},
            {"episode_length", info.episode_length},
            {"episodes_per_shard", info.episodes_per_shard},
            {"frameskip", info.frameskip},
            {"seed", info.seed},
            {"complete", info.complete},
            {"shards", shards},
            {"action_mean", info.action_mean},
            {"action_std", info.action_std},
            {"proprio_mean", info.proprio_mean},
            {"proprio_std", info.proprio_std}};
  return j.dump(2) + "\n";
}

absl::StatusOr<DatasetInfo> DatasetInfoFromJson(const std::string& text, const std::string& name) {
  Json j = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": not a JSON object"));
  }
  if (j.value("format", "") != kDatasetFormat) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": \"format\" is not \"", kDatasetFormat, "\""));
  }
  DatasetInfo info;
  try {
    info.env = j.at("env").get<std::string>();
    info.variant = j.at("variant").get<std::string>();
    info.policy = j.at("policy").get<std::string>();
    info.action_noise = j.at("action_noise").get<double>();
    // Datasets written before the field existed: the expert's only speed then (1.0), none for others.
    info.expert_max_step = j.contains("expert_max_step") ? j.at("expert_max_step").get<double>()
                                                         : (info.policy == "expert" ? 1.0 : 0.0);
    info.image_size = j.at("image_size").get<int>();
    info.action_dim = j.at("action_dim").get<int>();
    info.state_dim = j.at("state_dim").get<int>();
    info.proprio_dim = j.at("proprio_dim").get<int>();
    info.control_dt = j.at("control_dt").get<double>();
    info.num_episodes = j.at("num_episodes").get<int64_t>();
    info.episode_length = j.at("episode_length").get<int64_t>();
    info.episodes_per_shard = j.at("episodes_per_shard").get<int64_t>();
    info.frameskip = j.at("frameskip").get<int>();
    info.seed = j.at("seed").get<uint64_t>();
    info.complete = j.at("complete").get<bool>();
    for (const Json& s : j.at("shards")) {
      info.shards.push_back(
          {s.at("file").get<std::string>(), s.at("episodes").get<int64_t>(), s.at("steps").get<int64_t>()});
    }
    info.action_mean = j.at("action_mean").get<std::vector<double>>();
    info.action_std = j.at("action_std").get<std::vector<double>>();
    info.proprio_mean = j.at("proprio_mean").get<std::vector<double>>();
    info.proprio_std = j.at("proprio_std").get<std::vector<double>>();
  } catch (const Json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": ", e.what()));
  }
  if (info.image_size <= 0 || info.action_dim <= 0 || info.state_dim <= 0 || info.proprio_dim <= 0 ||
      info.num_episodes < 0 || info.episodes_per_shard <= 0 || info.frameskip <= 0) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": sizes must be positive"));
  }
  for (const ShardEntry& s : info.shards) {
    if (s.file.empty() || s.file.find('/') != std::string::npos || s.episodes < 0 || s.steps < 0) {
      return absl::InvalidArgumentError(absl::StrCat(name, ": bad shard entry '", s.file, "'"));
    }
  }
  return info;
}

absl::StatusOr<DatasetInfo> ReadDatasetInfo(const std::string& dir) {
  const std::string path = dir + "/" + kDatasetJson;
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open"));
  std::stringstream text;
  text << in.rdbuf();
  return DatasetInfoFromJson(text.str(), path);
}

absl::Status WriteDatasetInfo(const std::string& dir, const DatasetInfo& info) {
  const std::string path = dir + "/" + kDatasetJson;
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << DatasetInfoToJson(info);
    out.flush();
    if (!out) return absl::InternalError(absl::StrCat(tmp, ": write failed"));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return absl::InternalError(absl::StrCat(path, ": rename failed: ", ec.message()));
  return absl::OkStatus();
}

uint64_t ChecksumBytes(std::span<const uint8_t> bytes, uint64_t h) {
  constexpr uint64_t kPrime = 0x100000001B3ull;
  size_t i = 0;
  for (; i + 8 <= bytes.size(); i += 8) {
    uint64_t word;
    std::memcpy(&word, bytes.data() + i, 8);
    h = (h ^ word) * kPrime;
    h ^= h >> 29;
  }
  for (; i < bytes.size(); ++i) h = (h ^ bytes[i]) * kPrime;
  return h;
}

std::string ChecksumHex(uint64_t checksum) { return absl::StrFormat("%016x", checksum); }

}  // namespace sparseplan::sim
