// FloatArray from JSON, for command-line inputs (candidate chunks, executed actions): either nested
// arrays ([[[a, b], ...], ...], rectangular) or protobuf's JSON mapping ({"shape": [...], "values":
// [...]}), optionally wrapped in an object under `key` ({"candidates": ...}).
#ifndef SPARSEPLAN_CLIENT_FLOAT_ARRAY_JSON_H_
#define SPARSEPLAN_CLIENT_FLOAT_ARRAY_JSON_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "sparseplan/v1/types.pb.h"

namespace sparseplan::client {

// Parses `text` into a FloatArray of rank `rank`. InvalidArgument naming `field` (and the position
// inside the array) for malformed JSON, ragged arrays, a wrong rank, or values that are not finite numbers.
absl::StatusOr<v1::FloatArray> ParseFloatArrayJson(const std::string& text, int rank, absl::string_view field,
                                                   absl::string_view key = "");

// Reads and parses a JSON file (NotFound when unreadable).
absl::StatusOr<v1::FloatArray> ReadFloatArrayJson(const std::string& path, int rank, absl::string_view field,
                                                  absl::string_view key = "");

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_FLOAT_ARRAY_JSON_H_
