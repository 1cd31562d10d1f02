// The Models API over the model repository, as every transport serves it: descriptions of the hosted
// models (ModelsService over gRPC, GET /v1/models and POST /v1/models:load over HTTP).
#ifndef SPARSEPLAN_SERVER_MODEL_DESCRIPTION_H_
#define SPARSEPLAN_SERVER_MODEL_DESCRIPTION_H_

#include <string>

#include "absl/status/statusor.h"
#include "server/model_repository.h"
#include "sparseplan/v1/models.pb.h"

namespace sparseplan::server {

// Fills `out` with the description of a hosted (READY) model: its name, version, input shapes, action
// bounds, architecture and source.
void DescribeHosted(const HostedModel& hosted, v1::ModelDescription* out);

// Every served model, described. Thread-safe like ModelRepository::List.
v1::ListModelsResponse ListModels(const ModelRepository& models);

// The served model `name` at `version` ("": the latest), described; errors as ModelRepository::Get.
absl::StatusOr<v1::ModelDescription> DescribeModel(const ModelRepository& models, const std::string& name,
                                                   const std::string& version);

// Loads (or reloads) `name` at `version` ("": the latest) and describes it; errors as
// ModelRepository::Load. Blocks while the model loads and calibrates.
absl::StatusOr<v1::ModelDescription> LoadModel(ModelRepository& models, const std::string& name,
                                               const std::string& version);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_MODEL_DESCRIPTION_H_
