#include "train/bundle_export.h"

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "core/io/model_bundle.h"

namespace sparseplan::train {

absl::StatusOr<std::string> ReadTextFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open"));
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

absl::Status WriteTextFile(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return absl::InternalError(absl::StrCat(tmp, ": cannot write"));
    out << text;
    if (!out.flush()) return absl::InternalError(absl::StrCat(tmp, ": write failed"));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return absl::InternalError(absl::StrCat(path, ": rename failed: ", ec.message()));
  return absl::OkStatus();
}

absl::Status ExportBundle(const ParamStore& store, const io::ModelConfig& config, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat(dir, ": cannot create: ", ec.message()));
  std::vector<std::pair<std::string, torch::Tensor>> tensors;
  for (size_t i = 0; i < store.names().size(); ++i) {
    const std::string& name = store.names()[i];
    for (const char* prefix : kBundlePrefixes) {
      if (name.rfind(prefix, 0) == 0) tensors.emplace_back(name, store.tensors()[i]);
    }
  }
  if (auto s = WriteTensors(dir + "/" + config.weights_file, tensors, {{"format", "sparseplan.bundle/1"}});
      !s.ok()) {
    return s;
  }
  if (auto s = WriteTextFile(dir + "/model.json", io::ModelConfigToJson(config)); !s.ok()) return s;
  auto check = io::LoadModelBundle(dir);
  if (!check.ok()) {
    return absl::InternalError(
        absl::StrCat("export: the engine rejects the written bundle: ", check.status().message()));
  }
  return absl::OkStatus();
}

absl::Status LoadBundleParams(const std::string& dir, io::ModelConfig* config, ParamStore* store) {
  auto text = ReadTextFile(dir + "/model.json");
  if (!text.ok()) return text.status();
  auto parsed = io::ParseModelConfig(*text);
  if (!parsed.ok()) return parsed.status();
  *config = *parsed;
  std::map<std::string, torch::Tensor> tensors;
  if (auto s = ReadTensors(dir + "/" + config->weights_file, &tensors); !s.ok()) return s;
  for (const auto& e : io::ExpectedTensors(*config)) {
    auto it = tensors.find(e.name);
    if (it == tensors.end())
      return absl::InvalidArgumentError(absl::StrCat(dir, ": missing tensor ", e.name));
    store->Add(e.name, it->second);
  }
  return absl::OkStatus();
}

}  // namespace sparseplan::train
