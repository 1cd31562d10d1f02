#include "server/model_repository.h"

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "nlohmann/json.hpp"
#include "server/error_text.h"

namespace sparseplan::server {
namespace fs = std::filesystem;

bool VersionLess(const std::string& a, const std::string& b) {
  uint64_t x, y;
  const bool na = absl::SimpleAtoi(a, &x), nb = absl::SimpleAtoi(b, &y);
  if (na && nb) return x < y;
  if (na != nb) return na;  // numeric sorts first, so a non-numeric name is "newer" only among names
  return a < b;
}

namespace {

bool ValidName(const std::string& s) {
  if (s.empty() || s.size() > 128 || s == "." || s == "..") return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.';
  });
}

}  // namespace

absl::StatusOr<std::unique_ptr<ModelRepository>> ModelRepository::Create(
    const ModelRepositoryOptions& options, ComputePool& pool) {
  auto repo = std::unique_ptr<ModelRepository>(new ModelRepository(options, pool));
  if (absl::Status st = repo->LoadEmbedded(); !st.ok()) return st;
  if (!options.root.empty()) {
    std::error_code ec;
    if (!fs::is_directory(options.root, ec)) {
      return absl::NotFoundError(absl::StrCat("model repository ", options.root, ": not a folder"));
    }
    for (const auto& entry : fs::directory_iterator(options.root, ec)) {
      if (!entry.is_directory()) continue;
      const std::string name = entry.path().filename().string();
      if (!ValidName(name)) continue;
      auto loaded = repo->Load(name, "");
      if (!loaded.ok()) return loaded.status();
    }
  }
  return repo;
}

namespace {

// stop.json's threshold in `dir`; 0 when there is none. A file that is there but unusable is an error, so
// a typo never silently turns a robot's arrival check off.
absl::StatusOr<float> ReadStopCost(const std::string& dir) {
  const fs::path path = fs::path(dir) / "stop.json";
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return 0.0f;
  std::ifstream in(path);
  nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object() || !j.contains("threshold") || !j["threshold"].is_number()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path.string(), ": expected a JSON object with a numeric \"threshold\""));
  }
  const double t = j["threshold"].get<double>();
  if (!(t >= 0 && t < 1e30)) {
    return absl::InvalidArgumentError(
        absl::StrCat(path.string(), ": threshold ", t, " must be finite and >= 0"));
  }
  return static_cast<float>(t);
}

}  // namespace

absl::StatusOr<std::shared_ptr<HostedModel>> ModelRepository::MakeHosted(const std::string& name,
                                                                         const std::string& version,
                                                                         const std::string& source,
                                                                         std::unique_ptr<WorldModel> model) {
  auto hosted = std::make_shared<HostedModel>();
  hosted->name = name;
  hosted->version = version;
  hosted->source = source;
  if (fs::is_directory(source)) {
    auto stop = ReadStopCost(source);
    if (!stop.ok()) return stop.status();
    hosted->stop_cost = *stop;
  }
  hosted->model = std::move(model);
  if (options_.calibrate) {
    hosted->cost = std::make_shared<CostModel>(CostModel::Calibrate(*hosted->model, pool_));
  } else {
    // Nominal 50 GFLOP/s from the FLOP count: good enough until measurements correct it.
    const Predictor& p = hosted->model->predictor();
    const double per_row = p.SampleFlops(1, 1) / 50e9;
    hosted->cost = std::make_shared<CostModel>(hosted->model->config().predictor.num_hist, 1e-4, per_row,
                                               per_row / std::max(1, p.tokens_per_frame()));
  }
  return hosted;
}

absl::Status ModelRepository::LoadEmbedded() {
  std::unique_ptr<WorldModel> model;
  std::string source = "embedded";
  std::error_code ec;
  if (!options_.default_model_dir.empty() && fs::exists(options_.default_model_dir + "/model.json", ec)) {
    auto loaded = WorldModel::Load(options_.default_model_dir);
    if (!loaded.ok()) return loaded.status();
    model = std::move(*loaded);
    source = options_.default_model_dir;
  } else {
    // No trained default yet: a seeded random-weight model of the embedded scale stands in.
    auto created = WorldModel::Create(
        std::shared_ptr<const io::ModelBundle>(io::MakeRandomModelBundle(io::SmallConfig(), /*seed=*/1)));
    if (!created.ok()) return created.status();
    model = std::move(*created);
    source = "embedded (random weights)";
  }
  auto hosted = MakeHosted(options_.default_name, "1", source, std::move(model));
  if (!hosted.ok()) return hosted.status();
  absl::MutexLock lock(&mu_);
  models_[options_.default_name]["1"] = std::move(*hosted);
  return absl::OkStatus();
}

absl::StatusOr<std::shared_ptr<const HostedModel>> ModelRepository::Get(const std::string& name,
                                                                        const std::string& version) const {
  absl::MutexLock lock(&mu_);
  auto it = models_.find(name);
  if (it == models_.end() || it->second.empty()) {
    return absl::NotFoundError(absl::StrCat("model.name: no model ", ErrorValue(name), " is loaded"));
  }
  if (version.empty()) {
    auto best = std::max_element(it->second.begin(), it->second.end(),
                                 [](const auto& a, const auto& b) { return VersionLess(a.first, b.first); });
    return best->second;
  }
  auto v = it->second.find(version);
  if (v == it->second.end()) {
    return absl::NotFoundError(absl::StrCat("model.version: model ", ErrorValue(name),
                                            " has no loaded version ", ErrorValue(version)));
  }
  return v->second;
}

absl::StatusOr<std::shared_ptr<const HostedModel>> ModelRepository::Load(const std::string& name,
                                                                         const std::string& version) {
  if (options_.root.empty()) {
    return absl::FailedPreconditionError("this server has no model repository (--model-repository)");
  }
  if (!ValidName(name))
    return absl::InvalidArgumentError(
        absl::StrCat("name: invalid model name ", ErrorValue(name), " (1..128 of A-Z a-z 0-9 - _ .)"));
  if (!version.empty() && !ValidName(version)) {
    return absl::InvalidArgumentError(absl::StrCat("version: invalid version ", ErrorValue(version)));
  }
  absl::MutexLock load_lock(&load_mu_);
  const fs::path dir = fs::path(options_.root) / name;
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return absl::NotFoundError(absl::StrCat("name: no folder for model ", ErrorValue(name)));
  std::string chosen = version;
  if (chosen.empty()) {
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
      const std::string v = entry.path().filename().string();
      if (entry.is_directory() && ValidName(v) && (chosen.empty() || VersionLess(chosen, v))) chosen = v;
    }
    if (chosen.empty())
      return absl::NotFoundError(absl::StrCat("name: model ", ErrorValue(name), " has no version folders"));
  }
  const std::string path = (dir / chosen).string();
  if (!fs::is_directory(path, ec)) {
    return absl::NotFoundError(
        absl::StrCat("version: model ", ErrorValue(name), " has no version ", ErrorValue(chosen)));
  }
  auto model = WorldModel::Load(path);  // a failure leaves the served version untouched
  if (!model.ok()) return model.status();
  auto hosted = MakeHosted(name, chosen, path, std::move(*model));
  if (!hosted.ok()) return hosted.status();
  bool replaced = false;
  {
    absl::MutexLock lock(&mu_);
    auto& slot = models_[name][chosen];
    replaced = slot != nullptr;
    slot = *hosted;
  }
  if (replaced && retire_listener_) retire_listener_(name, chosen);
  return std::shared_ptr<const HostedModel>(*hosted);
}

absl::Status ModelRepository::Unload(const std::string& name, const std::string& version) {
  absl::Status st = EraseServed(name, version);
  if (st.ok() && retire_listener_) retire_listener_(name, version);
  return st;
}

absl::Status ModelRepository::EraseServed(const std::string& name, const std::string& version) {
  absl::MutexLock lock(&mu_);
  auto it = models_.find(name);
  if (it == models_.end())
    return absl::NotFoundError(absl::StrCat("model.name: no model ", ErrorValue(name), " is loaded"));
  if (version.empty()) {
    models_.erase(it);
    return absl::OkStatus();
  }
  if (it->second.erase(version) == 0) {
    return absl::NotFoundError(absl::StrCat("model.version: model ", ErrorValue(name),
                                            " has no loaded version ", ErrorValue(version)));
  }
  if (it->second.empty()) models_.erase(it);
  return absl::OkStatus();
}

std::vector<std::shared_ptr<const HostedModel>> ModelRepository::List() const {
  absl::MutexLock lock(&mu_);
  std::vector<std::shared_ptr<const HostedModel>> out;
  for (const auto& [name, versions] : models_)
    for (const auto& [v, m] : versions) out.push_back(m);
  return out;
}

bool ModelRepository::HasModels() const {
  absl::MutexLock lock(&mu_);
  return !models_.empty();
}

}  // namespace sparseplan::server
