#include "core/imagine/selectors.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "absl/strings/str_cat.h"

namespace sparseplan {

absl::StatusOr<SelectorKind> ParseSelectorKind(const std::string& name) {
  if (name == "full") return SelectorKind::kFull;
  if (name == "random") return SelectorKind::kRandom;
  if (name == "fixed") return SelectorKind::kFixed;
  if (name == "lhs") return SelectorKind::kLhs;
  if (name == "attention") return SelectorKind::kAttention;
  return absl::InvalidArgumentError(
      absl::StrCat("selector: unknown '", name, "' (expected full, random, fixed, lhs or attention)"));
}

const char* SelectorKindName(SelectorKind kind) {
  switch (kind) {
    case SelectorKind::kFull:
      return "full";
    case SelectorKind::kRandom:
      return "random";
    case SelectorKind::kFixed:
      return "fixed";
    case SelectorKind::kLhs:
      return "lhs";
    case SelectorKind::kAttention:
      return "attention";
  }
  return "unknown";
}

TokenSelector::TokenSelector(SelectorKind kind, int grid, uint64_t seed)
    : kind_(kind), grid_(grid), rng_(seed) {}

absl::StatusOr<TokenSubset> TokenSelector::Select(float drop_ratio, std::span<const float> cls_attention) {
  const int P = grid_ * grid_;
  if (!(drop_ratio >= 0.0f && drop_ratio < 1.0f)) {
    return absl::InvalidArgumentError(absl::StrCat("drop_ratio: ", drop_ratio, " outside [0, 1)"));
  }
  const int keep = KeptCount(P, drop_ratio);
  switch (kind_) {
    case SelectorKind::kFull:
      return FullSubset(P);
    case SelectorKind::kRandom:
      return RandomSubset(P, keep, rng_);
    case SelectorKind::kFixed:
      if (!fixed_ || fixed_->size() != keep) fixed_ = RandomSubset(P, keep, rng_);
      return *fixed_;
    case SelectorKind::kLhs:
      return SelectLhs(keep);
    case SelectorKind::kAttention: {
      if (static_cast<int>(cls_attention.size()) != P) {
        return absl::InvalidArgumentError(absl::StrCat("cls_attention: the attention selector needs ", P,
                                                       " values, got ", cls_attention.size()));
      }
      std::vector<int32_t> order(P);
      std::iota(order.begin(), order.end(), 0);
      std::stable_sort(order.begin(), order.end(),
                       [&](int32_t a, int32_t b) { return cls_attention[a] > cls_attention[b]; });
      order.resize(keep);
      std::sort(order.begin(), order.end());
      return TokenSubset{P, std::move(order)};
    }
  }
  return absl::InternalError("selector: unhandled kind");
}

TokenSubset TokenSelector::SelectLhs(int keep) {
  // Latin hypercube over the unit square: sample k sits in row stratum perm_r[k] and column stratum
  // perm_c[k] (keep strata per axis), jittered inside its cell, then snapped to the patch grid.
  // Collisions (two samples in one patch) move to the nearest free patch, so exactly `keep` are kept.
  const int P = grid_ * grid_;
  std::vector<int> perm_r(keep), perm_c(keep);
  std::iota(perm_r.begin(), perm_r.end(), 0);
  std::iota(perm_c.begin(), perm_c.end(), 0);
  for (int i = keep - 1; i > 0; --i) std::swap(perm_r[i], perm_r[rng_.UniformInt(i + 1)]);
  for (int i = keep - 1; i > 0; --i) std::swap(perm_c[i], perm_c[rng_.UniformInt(i + 1)]);
  std::vector<char> taken(P, 0);
  std::vector<int32_t> out;
  out.reserve(keep);
  for (int k = 0; k < keep; ++k) {
    const double y = (perm_r[k] + rng_.Uniform()) / keep, x = (perm_c[k] + rng_.Uniform()) / keep;
    const int gy = std::min(grid_ - 1, static_cast<int>(y * grid_));
    const int gx = std::min(grid_ - 1, static_cast<int>(x * grid_));
    int best = -1;
    double best_d = 1e300;
    for (int p = 0; p < P; ++p) {
      if (taken[p]) continue;
      const double dy = p / grid_ - gy, dx = p % grid_ - gx, d = dy * dy + dx * dx;
      if (d < best_d) best_d = d, best = p;
      if (d == 0) break;
    }
    taken[best] = 1;
    out.push_back(best);
  }
  std::sort(out.begin(), out.end());
  return {P, std::move(out)};
}

}  // namespace sparseplan
