#include "train/mae.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "train/vit_model.h"

namespace sparseplan::train {
namespace F = torch::nn::functional;

void InitMaeDecoder(const io::EncoderConfig& e, const MaeOptions& o, ParamStore* store) {
  const int W = o.decoder_width, P = e.num_patches(), p = e.patch_size;
  store->Add("mae.embed.weight", TruncNormal({W, e.width}, 0.02));
  store->Add("mae.embed.bias", torch::zeros({W}));
  store->Add("mae.mask_token", TruncNormal({1, 1, W}, 0.02));
  store->Add("mae.pos_embed", TruncNormal({1, 1 + P, W}, 0.02));
  for (int i = 0; i < o.decoder_depth; ++i) {
    InitVitBlock(absl::StrCat("mae.blocks.", i, "."), W, o.decoder_mlp, false, store);
  }
  store->Add("mae.norm.weight", torch::ones({W}));
  store->Add("mae.norm.bias", torch::zeros({W}));
  store->Add("mae.pred.weight", TruncNormal({p * p * 3, W}, 0.02));
  store->Add("mae.pred.bias", torch::zeros({p * p * 3}));
}

torch::Tensor MaeLoss(const ParamStore& s, const io::EncoderConfig& e, const MaeOptions& o,
                      const torch::Tensor& images) {
  const int64_t B = images.size(0), P = e.num_patches(), W = o.decoder_width;
  const int64_t keep = std::max<int64_t>(1, std::llround(static_cast<double>(P) * (1.0 - o.mask_ratio)));
  torch::Tensor order = torch::argsort(torch::rand({B, P}), /*dim=*/1,
                                       /*descending=*/false);  // (B, P) random permutation per image
  torch::Tensor kept = order.slice(1, 0, keep);
  EncodedFrames enc = EncodeImages(s, e, images, kept);
  torch::Tensor x = torch::cat({enc.cls.unsqueeze(1), enc.patches}, 1);
  x = F::linear(x, s.at("mae.embed.weight"), s.at("mae.embed.bias"));  // (B, 1 + keep, W)
  // Scatter the visible tokens back to their positions; hidden positions get the mask token.
  torch::Tensor full = s.at("mae.mask_token").expand({B, P, W}).clone();
  full = full.scatter(1, kept.unsqueeze(-1).expand({B, keep, W}), x.slice(1, 1).to(full.scalar_type()));
  x = torch::cat({x.slice(1, 0, 1).to(full.scalar_type()), full}, 1) + s.at("mae.pos_embed");
  for (int i = 0; i < o.decoder_depth; ++i) {
    x = VitBlock(s, absl::StrCat("mae.blocks.", i, "."), x, o.decoder_heads, 1e-6, false);
  }
  x = torch::layer_norm(x, {W}, s.at("mae.norm.weight"), s.at("mae.norm.bias"), 1e-6);
  torch::Tensor pred =
      F::linear(x.slice(1, 1), s.at("mae.pred.weight"), s.at("mae.pred.bias"));  // (B, P, p*p*3)
  torch::Tensor target = Patchify(images, e.patch_size);
  torch::Tensor hidden = torch::ones({B, P}).scatter(1, kept, 0.0);  // 1 = hidden
  torch::Tensor per_patch = (pred.to(torch::kFloat32) - target).pow(2).mean(-1);
  return (per_patch * hidden).sum() / hidden.sum();
}

}  // namespace sparseplan::train
