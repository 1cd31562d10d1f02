// What the safetensors reader (safetensors.cc) and writer (safetensors_writer.cc) share about the format
// beyond the public dtype table: the reserved metadata key, overflow-checked element and byte counts, and
// error messages that name the file and the tensor. Internal to core/io: callers include
// core/io/safetensors.h.
#ifndef SPARSEPLAN_CORE_IO_SAFETENSORS_FORMAT_H_
#define SPARSEPLAN_CORE_IO_SAFETENSORS_FORMAT_H_

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/string_view.h"

namespace sparseplan::io::safetensors_format {

// The header key that holds the string metadata map instead of a tensor.
inline constexpr const char* kMetadataKey = "__metadata__";

// `s` in single quotes with control and non-UTF-8 bytes C-escaped, so a name from an untrusted header keeps
// an error message on one readable line.
std::string Quote(const std::string& s);

// InvalidArgument "<file>: tensor '<tensor>': <problem>".
absl::Status TensorError(const std::string& file, const std::string& tensor, absl::string_view problem);

// Product of `dims`; nullopt when a dim or a running product leaves int64 range (the reference library
// rejects such shapes too, and TensorView::NumElements relies on it never overflowing).
std::optional<uint64_t> CheckedNumElements(std::span<const uint64_t> dims);

// a * b; nullopt on uint64 overflow.
std::optional<uint64_t> CheckedMul(uint64_t a, uint64_t b);

// "[d0, d1, ...]" for error messages.
template <typename T>
std::string ShapeString(const std::vector<T>& shape) {
  return absl::StrCat("[", absl::StrJoin(shape, ", "), "]");
}

}  // namespace sparseplan::io::safetensors_format

#endif  // SPARSEPLAN_CORE_IO_SAFETENSORS_FORMAT_H_
