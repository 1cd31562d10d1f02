// ModelRepository: the world models this server hosts, by name and version.
//
// Folder layout: <root>/<name>/<version>/model.json + weights. The latest version of a name is the
// highest numeric version folder (non-numeric names sort after, lexicographically). Loading replaces
// the served version only once the new one has loaded and calibrated; a failed load keeps the old one.
// In-flight requests hold shared_ptrs, so unloading never pulls a model out from under them.
#ifndef SPARSEPLAN_SERVER_MODEL_REPOSITORY_H_
#define SPARSEPLAN_SERVER_MODEL_REPOSITORY_H_

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "core/model/world_model.h"
#include "server/cost_model.h"

namespace sparseplan::server {

struct HostedModel {
  std::string name;
  std::string version;
  std::string source;  // folder, or "embedded"
  std::shared_ptr<const WorldModel> model;
  std::shared_ptr<CostModel> cost;
  // The calibrated arrival threshold from the bundle folder's stop.json ("threshold"; made by
  // `sparseplan-eval calibrate`): a robot has arrived once a reply's observed_cost is below it. 0: none.
  float stop_cost = 0;
};

struct ModelRepositoryOptions {
  std::string root;               // repository folder; "" serves only the embedded default
  std::string default_model_dir;  // bundle folder of the embedded default model ("" or missing: generated)
  std::string default_name = "default";
  bool calibrate = true;  // time calibration rollouts at load (SLO-aware sparsity)
};

// Thread-safe.
class ModelRepository {
 public:
  // Loads the embedded default and, when root is set, the latest version of every model under it.
  static absl::StatusOr<std::unique_ptr<ModelRepository>> Create(const ModelRepositoryOptions& options,
                                                                 ComputePool& pool);

  // NotFound naming the model (and version) when absent.
  absl::StatusOr<std::shared_ptr<const HostedModel>> Get(const std::string& name,
                                                         const std::string& version) const;
  // Loads <root>/<name>/<version> (version "" = latest). Errors: NotFound (no such folder),
  // InvalidArgument (bad bundle, message from the loader), FailedPrecondition (no repository root).
  absl::StatusOr<std::shared_ptr<const HostedModel>> Load(const std::string& name,
                                                          const std::string& version);
  // Stops serving a version ("" = every version of the name). NotFound when it is not loaded.
  absl::Status Unload(const std::string& name, const std::string& version);
  std::vector<std::shared_ptr<const HostedModel>> List() const;
  // True when at least one model is served (readiness).
  bool HasModels() const;
  // Called (outside the repository's locks) after a version stops being served: unloaded (version ""
  // when every version of the name was), or replaced by a reload of the same version. Set once,
  // before serving.
  void SetRetireListener(std::function<void(const std::string& name, const std::string& version)> listener) {
    retire_listener_ = std::move(listener);
  }

 private:
  ModelRepository(const ModelRepositoryOptions& options, ComputePool& pool)
      : options_(options), pool_(pool) {}
  absl::StatusOr<std::shared_ptr<HostedModel>> MakeHosted(const std::string& name, const std::string& version,
                                                          const std::string& source,
                                                          std::unique_ptr<WorldModel> model);
  absl::Status LoadEmbedded();
  absl::Status EraseServed(const std::string& name, const std::string& version);

  ModelRepositoryOptions options_;
  ComputePool& pool_;
  std::function<void(const std::string&, const std::string&)> retire_listener_;
  absl::Mutex load_mu_;  // one load at a time; never held while serving Get
  mutable absl::Mutex mu_;
  // name -> version -> model
  std::map<std::string, std::map<std::string, std::shared_ptr<const HostedModel>>> models_
      ABSL_GUARDED_BY(mu_);
};

// "10" > "9"; numeric versions before non-numeric ones.
bool VersionLess(const std::string& a, const std::string& b);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_MODEL_REPOSITORY_H_
