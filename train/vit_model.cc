#include "train/vit_model.h"

#include <cmath>
#include <cstring>
#include <limits>

#include "absl/strings/str_cat.h"

namespace sparseplan::train {
namespace F = torch::nn::functional;

torch::Tensor TruncNormal(std::vector<int64_t> shape, double std) {
  return torch::randn(shape).clamp_(-2.0, 2.0).mul_(std);
}

torch::Tensor MultiHeadAttention(const torch::Tensor& x, const torch::Tensor& qkv_w,
                                 const torch::Tensor& qkv_b, int heads, int dim_head,
                                 const torch::Tensor& allowed) {
  const int64_t B = x.size(0), N = x.size(1);
  torch::Tensor qkv = F::linear(x, qkv_w, qkv_b).view({B, N, 3, heads, dim_head}).permute({2, 0, 3, 1, 4});
  torch::Tensor q = qkv[0], k = qkv[1], v = qkv[2];  // (B, h, N, dh)
  torch::Tensor logits =
      torch::matmul(q, k.transpose(-2, -1)) * (1.0 / std::sqrt(static_cast<double>(dim_head)));
  if (allowed.defined())
    logits = logits.masked_fill(allowed.logical_not(), -std::numeric_limits<float>::infinity());
  torch::Tensor attn = torch::softmax(logits, -1);
  return torch::matmul(attn.to(v.scalar_type()), v).transpose(1, 2).reshape({B, N, heads * dim_head});
}

void InitVitBlock(const std::string& prefix, int width, int mlp_width, bool layer_scale, ParamStore* store) {
  store->Add(prefix + "norm1.weight", torch::ones({width}));
  store->Add(prefix + "norm1.bias", torch::zeros({width}));
  store->Add(prefix + "attn.qkv.weight", TruncNormal({3 * width, width}, 0.02));
  store->Add(prefix + "attn.qkv.bias", torch::zeros({3 * width}));
  store->Add(prefix + "attn.proj.weight", TruncNormal({width, width}, 0.02));
  store->Add(prefix + "attn.proj.bias", torch::zeros({width}));
  if (layer_scale) store->Add(prefix + "ls1.gamma", torch::full({width}, 1e-1));
  store->Add(prefix + "norm2.weight", torch::ones({width}));
  store->Add(prefix + "norm2.bias", torch::zeros({width}));
  store->Add(prefix + "mlp.fc1.weight", TruncNormal({mlp_width, width}, 0.02));
  store->Add(prefix + "mlp.fc1.bias", torch::zeros({mlp_width}));
  store->Add(prefix + "mlp.fc2.weight", TruncNormal({width, mlp_width}, 0.02));
  store->Add(prefix + "mlp.fc2.bias", torch::zeros({width}));
  if (layer_scale) store->Add(prefix + "ls2.gamma", torch::full({width}, 1e-1));
}

torch::Tensor VitBlock(const ParamStore& s, const std::string& p, const torch::Tensor& x, int heads,
                       double eps, bool layer_scale) {
  const int64_t W = x.size(-1);
  torch::Tensor h = torch::layer_norm(x, {W}, s.at(p + "norm1.weight"), s.at(p + "norm1.bias"), eps);
  h = MultiHeadAttention(h, s.at(p + "attn.qkv.weight"), s.at(p + "attn.qkv.bias"), heads,
                         static_cast<int>(W / heads), {});
  h = F::linear(h, s.at(p + "attn.proj.weight"), s.at(p + "attn.proj.bias"));
  torch::Tensor y = x + (layer_scale ? h * s.at(p + "ls1.gamma") : h);
  h = torch::layer_norm(y, {W}, s.at(p + "norm2.weight"), s.at(p + "norm2.bias"), eps);
  h = F::linear(torch::gelu(F::linear(h, s.at(p + "mlp.fc1.weight"), s.at(p + "mlp.fc1.bias"))),
                s.at(p + "mlp.fc2.weight"), s.at(p + "mlp.fc2.bias"));
  return y + (layer_scale ? h * s.at(p + "ls2.gamma") : h);
}

void InitEncoder(const io::EncoderConfig& c, ParamStore* store) {
  const int E = c.width, p = c.patch_size, g = c.pos_embed_grid;
  const bool ls = c.variant == io::EncoderVariant::kDinoV2;
  store->Add("encoder.cls_token", TruncNormal({1, 1, E}, 0.02));
  store->Add("encoder.pos_embed", TruncNormal({1, 1 + g * g, E}, 0.02));
  store->Add("encoder.patch_embed.proj.weight", TruncNormal({E, 3, p, p}, 0.02));
  store->Add("encoder.patch_embed.proj.bias", torch::zeros({E}));
  for (int i = 0; i < c.depth; ++i)
    InitVitBlock(absl::StrCat("encoder.blocks.", i, "."), E, c.mlp_width, ls, store);
  store->Add("encoder.norm.weight", torch::ones({E}));
  store->Add("encoder.norm.bias", torch::zeros({E}));
}

torch::Tensor FramesToTensor(const uint8_t* const* frames, int64_t n, int size, const io::EncoderConfig& c) {
  torch::Tensor out = torch::empty({n, size, size, 3}, torch::kUInt8);
  const size_t bytes = static_cast<size_t>(size) * size * 3;
  for (int64_t i = 0; i < n; ++i) std::memcpy(out[i].data_ptr<uint8_t>(), frames[i], bytes);
  torch::Tensor x = out.permute({0, 3, 1, 2}).to(torch::kFloat32).div_(255.0);
  torch::Tensor mean = torch::tensor({c.pixel_mean[0], c.pixel_mean[1], c.pixel_mean[2]}).view({1, 3, 1, 1});
  torch::Tensor std = torch::tensor({c.pixel_std[0], c.pixel_std[1], c.pixel_std[2]}).view({1, 3, 1, 1});
  x = (x - mean) / std;
  if (size != c.image_size) {
    x = F::interpolate(x, F::InterpolateFuncOptions()
                              .size(std::vector<int64_t>{c.image_size, c.image_size})
                              .mode(torch::kBilinear)
                              .align_corners(false));
  }
  return x.contiguous();
}

EncodedFrames EncodeImages(const ParamStore& s, const io::EncoderConfig& c, const torch::Tensor& images,
                           const torch::Tensor& keep) {
  const int64_t B = images.size(0), E = c.width;
  const bool ls = c.variant == io::EncoderVariant::kDinoV2;
  torch::Tensor x =
      F::conv2d(images, s.at("encoder.patch_embed.proj.weight"),
                F::Conv2dFuncOptions().bias(s.at("encoder.patch_embed.proj.bias")).stride(c.patch_size));
  x = x.flatten(2).transpose(1, 2);  // (B, P, E)
  const torch::Tensor& pos = s.at("encoder.pos_embed");
  x = x + pos.slice(1, 1);
  if (keep.defined()) x = torch::gather(x, 1, keep.unsqueeze(-1).expand({B, keep.size(1), E}));
  torch::Tensor cls = (s.at("encoder.cls_token") + pos.slice(1, 0, 1)).expand({B, 1, E});
  x = torch::cat({cls, x}, 1);
  for (int i = 0; i < c.depth; ++i) {
    x = VitBlock(s, absl::StrCat("encoder.blocks.", i, "."), x, c.heads, c.layer_norm_eps, ls);
  }
  x = torch::layer_norm(x, {E}, s.at("encoder.norm.weight"), s.at("encoder.norm.bias"), c.layer_norm_eps);
  return {x.slice(1, 1), x.select(1, 0)};
}

torch::Tensor Patchify(const torch::Tensor& images, int p) {
  const int64_t B = images.size(0), G = images.size(2) / p;
  return images.view({B, 3, G, p, G, p}).permute({0, 2, 4, 3, 5, 1}).reshape({B, G * G, p * p * 3});
}

}  // namespace sparseplan::train
