#include "bench/eval/objective.h"

#include <algorithm>

#include "core/model/embedders.h"

namespace sparseplan::eval {

std::vector<float> EmbedRawProprio(const WorldModel& model, std::span<const double> raw) {
  const auto& pc = model.config().proprio;
  std::vector<float> in(raw.begin(), raw.end()), norm(in.size()), emb(pc.emb_dim);
  NormalizeVectors(pc, in.data(), 1, norm.data());
  model.EmbedProprio(norm.data(), 1, emb.data(), pc.emb_dim);
  return emb;
}

double ObjectiveCost(const WorldModel& model, const float* visual, const float* goal_visual,
                     std::span<const int32_t> subset, const std::vector<float>& proprio_emb,
                     const std::vector<float>& goal_proprio_emb, float alpha) {
  const int T = model.predictor_tokens(), E = model.visual_width();
  const int S = subset.empty() ? T : static_cast<int>(subset.size());
  double v = 0;
  for (int s = 0; s < S; ++s) {
    const size_t i = static_cast<size_t>(subset.empty() ? s : subset[s]) * E;
    for (int k = 0; k < E; ++k) {
      const double d = static_cast<double>(visual[i + k]) - goal_visual[i + k];
      v += d * d;
    }
  }
  double p = 0;
  for (size_t k = 0; k < proprio_emb.size(); ++k) {
    const double d = static_cast<double>(proprio_emb[k]) - goal_proprio_emb[k];
    p += d * d;
  }
  const double a = alpha >= 0 ? alpha : model.config().alpha;
  return v / (static_cast<double>(S) * E) + a * p / std::max<size_t>(proprio_emb.size(), 1);
}

}  // namespace sparseplan::eval
