#include "train/adamw.h"

#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"

namespace sparseplan::train {

AdamW::AdamW(const ParamStore& store, const std::vector<std::string>& prefixes, AdamWOptions options)
    : options_(options) {
  for (size_t i = 0; i < store.names().size(); ++i) {
    const std::string& name = store.names()[i];
    bool selected = false;
    for (const auto& p : prefixes) selected = selected || name.rfind(p, 0) == 0;
    if (!selected) continue;
    const torch::Tensor& t = store.tensors()[i];
    names_.push_back(name);
    params_.push_back(t);
    m_.push_back(torch::zeros_like(t).detach());
    v_.push_back(torch::zeros_like(t).detach());
    const bool embedding = name.find("pos_embed") != std::string::npos ||
                           name.find("cls_token") != std::string::npos ||
                           name.find("mask_token") != std::string::npos;
    decay_.push_back(t.dim() >= 2 && !embedding);
  }
}

void AdamW::ZeroGrad() {
  for (auto& p : params_) {
    if (p.grad().defined()) p.mutable_grad().zero_();
  }
}

void AdamW::Step(double lr) {
  torch::NoGradGuard no_grad;
  ++steps_;
  const double bc1 = 1.0 - std::pow(options_.beta1, static_cast<double>(steps_));
  const double bc2 = 1.0 - std::pow(options_.beta2, static_cast<double>(steps_));
  for (size_t i = 0; i < params_.size(); ++i) {
    torch::Tensor& p = params_[i];
    if (!p.grad().defined()) continue;
    const torch::Tensor g = p.grad();
    if (decay_[i] && options_.weight_decay > 0) p.mul_(1.0 - lr * options_.weight_decay);
    m_[i].mul_(options_.beta1).add_(g, 1.0 - options_.beta1);
    v_[i].mul_(options_.beta2).addcmul_(g, g, 1.0 - options_.beta2);
    const torch::Tensor denom = (v_[i] / bc2).sqrt_().add_(options_.eps);
    p.addcdiv_(m_[i], denom, -lr / bc1);
  }
}

void AdamW::AppendState(std::vector<std::pair<std::string, torch::Tensor>>* out) const {
  for (size_t i = 0; i < names_.size(); ++i) {
    out->emplace_back("adam_m/" + names_[i], m_[i]);
    out->emplace_back("adam_v/" + names_[i], v_[i]);
  }
}

absl::Status AdamW::LoadState(const std::map<std::string, torch::Tensor>& tensors, int64_t steps) {
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < names_.size(); ++i) {
    auto m = tensors.find("adam_m/" + names_[i]);
    auto v = tensors.find("adam_v/" + names_[i]);
    if (m == tensors.end() || v == tensors.end() || m->second.sizes() != m_[i].sizes() ||
        v->second.sizes() != v_[i].sizes()) {
      return absl::InvalidArgumentError(
          absl::StrCat("checkpoint: optimizer state for ", names_[i], " is missing or has the wrong shape"));
    }
    m_[i].copy_(m->second);
    v_[i].copy_(v->second);
  }
  steps_ = steps;
  return absl::OkStatus();
}

double WarmupCosine(int64_t step, int64_t total, int64_t warmup, double peak, double final_fraction) {
  if (warmup > 0 && step < warmup) return peak * static_cast<double>(step + 1) / static_cast<double>(warmup);
  const double span = static_cast<double>(std::max<int64_t>(1, total - warmup));
  const double progress = std::min(1.0, static_cast<double>(step - warmup) / span);
  const double cosine = 0.5 * (1.0 + std::cos(std::numbers::pi * progress));
  return peak * (final_fraction + (1.0 - final_fraction) * cosine);
}

}  // namespace sparseplan::train
