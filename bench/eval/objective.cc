#include "bench/eval/objective.h"

#include "core/model/embedders.h"

namespace sparseplan::eval {

std::vector<float> NormalizeRaw(const io::VectorInputConfig& config, std::span<const double> raw) {
  std::vector<float> in(raw.begin(), raw.end()), out(raw.size());
  NormalizeVectors(config, in.data(), static_cast<int64_t>(in.size()), out.data());
  return out;
}

std::vector<double> DenormalizeToRaw(const io::VectorInputConfig& config, std::span<const float> norm) {
  std::vector<float> out(norm.size());
  DenormalizeVectors(config, norm.data(), static_cast<int64_t>(norm.size()), out.data());
  return {out.begin(), out.end()};
}

std::vector<float> EmbedRawProprio(const WorldModel& model, std::span<const double> raw) {
  const auto& pc = model.config().proprio;
  return EmbedNormalizedProprio(model, NormalizeRaw(pc, raw).data());
}

}  // namespace sparseplan::eval
