#include "core/model/frame_cost.h"

#include <algorithm>

namespace sparseplan {

std::vector<float> EmbedNormalizedProprio(const WorldModel& model, const float* proprio) {
  const int emb = model.config().proprio.emb_dim;
  std::vector<float> out(emb);
  model.EmbedProprio(proprio, 1, out.data(), emb);
  return out;
}

double FrameCost(const WorldModel& model, const float* visual, const float* goal_visual,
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

}  // namespace sparseplan
