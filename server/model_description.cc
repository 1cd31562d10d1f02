#include "server/model_description.h"

namespace sparseplan::server {
namespace {

absl::StatusOr<v1::ModelDescription> Described(
    const absl::StatusOr<std::shared_ptr<const HostedModel>>& hosted) {
  if (!hosted.ok()) return hosted.status();
  v1::ModelDescription description;
  DescribeHosted(**hosted, &description);
  return description;
}

}  // namespace

void DescribeHosted(const HostedModel& hosted, v1::ModelDescription* out) {
  const io::ModelConfig& c = hosted.model->config();
  out->set_name(hosted.name);
  out->set_version(hosted.version);
  out->set_state("READY");
  out->set_image_size(c.encoder.image_size);
  out->set_num_patches(c.num_patches());
  out->set_num_hist(c.predictor.num_hist);
  out->set_frameskip(c.frameskip);
  out->set_action_dim(c.action.dim);
  out->set_proprio_dim(c.proprio.dim);
  for (float v : c.action.low) out->add_action_low(v);
  for (float v : c.action.high) out->add_action_high(v);
  out->set_encoder_variant(c.encoder.variant == io::EncoderVariant::kDinoV2 ? "dinov2" : "dino_v1");
  out->set_pos_embedding(c.predictor.pos_embedding == io::PosEmbedding::kFrame ? "frame" : "spatiotemporal");
  out->set_predictor_depth(c.predictor.depth);
  out->set_alpha(c.alpha);
  out->set_source(hosted.source);
}

v1::ListModelsResponse ListModels(const ModelRepository& models) {
  v1::ListModelsResponse response;
  for (const auto& m : models.List()) DescribeHosted(*m, response.add_models());
  return response;
}

absl::StatusOr<v1::ModelDescription> DescribeModel(const ModelRepository& models, const std::string& name,
                                                   const std::string& version) {
  return Described(models.Get(name, version));
}

absl::StatusOr<v1::ModelDescription> LoadModel(ModelRepository& models, const std::string& name,
                                               const std::string& version) {
  return Described(models.Load(name, version));
}

}  // namespace sparseplan::server
