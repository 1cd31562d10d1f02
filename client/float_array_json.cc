#include "client/float_array_json.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

#include "absl/strings/str_cat.h"
#include "nlohmann/json.hpp"

namespace sparseplan::client {
namespace {

using Json = nlohmann::json;

// Walks a nested array, recording the shape at first sight of each depth and checking it afterwards.
absl::Status Flatten(const Json& node, int depth, int rank, std::vector<int64_t>* shape, v1::FloatArray* out,
                     const std::string& where) {
  if (depth == rank) {
    if (!node.is_number()) return absl::InvalidArgumentError(absl::StrCat(where, ": expected a number"));
    const double v = node.get<double>();
    if (!std::isfinite(v)) return absl::InvalidArgumentError(absl::StrCat(where, ": not finite"));
    out->add_values(static_cast<float>(v));
    return absl::OkStatus();
  }
  if (!node.is_array()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": expected an array (rank ", rank, ")"));
  }
  const int64_t n = static_cast<int64_t>(node.size());
  if (static_cast<int>(shape->size()) == depth) {
    shape->push_back(n);
  } else if ((*shape)[depth] != n) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": ", n, " elements where earlier rows have ",
                                                   (*shape)[depth], " (ragged array)"));
  }
  if (n == 0) return absl::InvalidArgumentError(absl::StrCat(where, ": empty array"));
  for (int64_t i = 0; i < n; ++i) {
    if (absl::Status st = Flatten(node[i], depth + 1, rank, shape, out, absl::StrCat(where, "[", i, "]"));
        !st.ok()) {
      return st;
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<int64_t> Dim(const Json& d, const std::string& where) {
  if (d.is_number_integer()) return d.get<int64_t>();
  if (d.is_string()) {  // protobuf's JSON mapping writes int64 as strings
    try {
      size_t used = 0;
      const int64_t v = std::stoll(d.get<std::string>(), &used);
      if (used == d.get<std::string>().size()) return v;
    } catch (...) {
    }
  }
  return absl::InvalidArgumentError(absl::StrCat(where, ": expected an integer"));
}

}  // namespace

absl::StatusOr<v1::FloatArray> ParseFloatArrayJson(const std::string& text, int rank, absl::string_view field,
                                                   absl::string_view key) {
  Json j = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(field, ": not valid JSON"));
  std::string where(field);
  if (!key.empty() && j.is_object() && j.contains(std::string(key))) {
    j = j[std::string(key)];
    absl::StrAppend(&where, ".", key);
  }
  v1::FloatArray out;
  if (j.is_object()) {
    if (!j.contains("shape") || !j.contains("values") || !j["shape"].is_array() || !j["values"].is_array()) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": an object needs \"shape\" and \"values\" arrays"));
    }
    if (static_cast<int>(j["shape"].size()) != rank) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ".shape: rank ", j["shape"].size(), ", expected ", rank));
    }
    int64_t count = 1;
    for (size_t i = 0; i < j["shape"].size(); ++i) {
      absl::StatusOr<int64_t> d = Dim(j["shape"][i], absl::StrCat(where, ".shape[", i, "]"));
      if (!d.ok()) return d.status();
      if (*d <= 0) return absl::InvalidArgumentError(absl::StrCat(where, ".shape[", i, "]: must be > 0"));
      out.add_shape(*d);
      count *= *d;
    }
    if (static_cast<int64_t>(j["values"].size()) != count) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ".values: ", j["values"].size(), " values, the shape needs ", count));
    }
    for (size_t i = 0; i < j["values"].size(); ++i) {
      const Json& v = j["values"][i];
      if (!v.is_number() || !std::isfinite(v.get<double>())) {
        return absl::InvalidArgumentError(absl::StrCat(where, ".values[", i, "]: expected a finite number"));
      }
      out.add_values(v.get<float>());
    }
    return out;
  }
  std::vector<int64_t> shape;
  if (absl::Status st = Flatten(j, 0, rank, &shape, &out, where); !st.ok()) return st;
  for (int64_t d : shape) out.add_shape(d);
  return out;
}

absl::StatusOr<v1::FloatArray> ReadFloatArrayJson(const std::string& path, int rank, absl::string_view field,
                                                  absl::string_view key) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(field, ": cannot read '", path, "'"));
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseFloatArrayJson(ss.str(), rank, field, key);
}

}  // namespace sparseplan::client
