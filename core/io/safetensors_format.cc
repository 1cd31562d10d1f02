#include "core/io/safetensors_format.h"

#include <limits>
#include <utility>

#include "absl/strings/escaping.h"
#include "core/io/safetensors.h"

namespace sparseplan::io {
namespace safetensors_format {

std::string Quote(const std::string& s) { return absl::StrCat("'", absl::Utf8SafeCHexEscape(s), "'"); }

absl::Status TensorError(const std::string& file, const std::string& tensor, absl::string_view problem) {
  return absl::InvalidArgumentError(absl::StrCat(file, ": tensor ", Quote(tensor), ": ", problem));
}

std::optional<uint64_t> CheckedNumElements(std::span<const uint64_t> dims) {
  uint64_t n = 1;
  for (uint64_t d : dims) {
    if (d > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) return std::nullopt;
    if (d != 0 && n > static_cast<uint64_t>(std::numeric_limits<int64_t>::max()) / d) return std::nullopt;
    n *= d;
  }
  return n;
}

std::optional<uint64_t> CheckedMul(uint64_t a, uint64_t b) {
  if (a != 0 && b > std::numeric_limits<uint64_t>::max() / a) return std::nullopt;
  return a * b;
}

}  // namespace safetensors_format

absl::StatusOr<DType> ParseDType(const std::string& name) {
  static constexpr std::pair<const char*, DType> kNames[] = {
      {"F32", DType::kF32}, {"F16", DType::kF16}, {"BF16", DType::kBF16}, {"U8", DType::kU8},
      {"I8", DType::kI8},   {"I32", DType::kI32}, {"I64", DType::kI64},   {"F64", DType::kF64},
  };
  for (const auto& [n, d] : kNames) {
    if (name == n) return d;
  }
  return absl::InvalidArgumentError(absl::StrCat("unknown dtype ", safetensors_format::Quote(name)));
}

const char* DTypeName(DType dtype) {
  switch (dtype) {
    case DType::kF32:
      return "F32";
    case DType::kF16:
      return "F16";
    case DType::kBF16:
      return "BF16";
    case DType::kU8:
      return "U8";
    case DType::kI8:
      return "I8";
    case DType::kI32:
      return "I32";
    case DType::kI64:
      return "I64";
    case DType::kF64:
      return "F64";
  }
  return "?";
}

size_t DTypeSize(DType dtype) {
  switch (dtype) {
    case DType::kU8:
    case DType::kI8:
      return 1;
    case DType::kF16:
    case DType::kBF16:
      return 2;
    case DType::kF32:
    case DType::kI32:
      return 4;
    case DType::kI64:
    case DType::kF64:
      return 8;
  }
  return 1;
}

}  // namespace sparseplan::io
