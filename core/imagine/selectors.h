// TokenSelector: picks the token subset for each planning step (the paper's selector study).
#ifndef SPARSEPLAN_CORE_IMAGINE_SELECTORS_H_
#define SPARSEPLAN_CORE_IMAGINE_SELECTORS_H_

#include <cstdint>
#include <optional>
#include <span>
#include <string>

#include "absl/status/statusor.h"
#include "core/imagine/token_subset.h"
#include "core/ops/rng.h"

namespace sparseplan {

enum class SelectorKind {
  kFull,       // every patch (drop ratio ignored)
  kRandom,     // a new uniform random subset on every Select (the paper's default)
  kFixed,      // one random subset drawn at the first Select of an episode, then kept
  kLhs,        // Latin-hypercube: stratified over the patch grid's rows and columns
  kAttention,  // the patches with the highest encoder CLS attention (an importance baseline)
};

// "full", "random", "fixed", "lhs", "attention" <-> kind. InvalidArgument names unknown kinds.
absl::StatusOr<SelectorKind> ParseSelectorKind(const std::string& name);
const char* SelectorKindName(SelectorKind kind);

// Per-episode selector state. Not thread-safe: one per session.
class TokenSelector {
 public:
  // grid: patches per side (P = grid * grid).
  TokenSelector(SelectorKind kind, int grid, uint64_t seed);

  // Subset for the next planning step. cls_attention (P), averaged over heads, is needed by kAttention
  // (InvalidArgument without it). REQUIRES: 0 <= drop_ratio < 1.
  absl::StatusOr<TokenSubset> Select(float drop_ratio, std::span<const float> cls_attention = {});

  // Forget the fixed subset (a new episode).
  void ResetEpisode() { fixed_.reset(); }

  SelectorKind kind() const { return kind_; }

 private:
  TokenSubset SelectLhs(int keep);

  SelectorKind kind_;
  int grid_;
  Rng rng_;
  std::optional<TokenSubset> fixed_;
};

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_IMAGINE_SELECTORS_H_
