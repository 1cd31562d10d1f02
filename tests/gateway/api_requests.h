// JSON bodies for the gateway tests, written by hand the way an HTTP client would (protobuf's JSON
// mapping: lowerCamelCase names, int64 as strings, bytes as base64), for the embedded default model
// (64x64 RGB frames, 2-d actions, 4-d proprio, frameskip 5, num_hist 3).
#ifndef SPARSEPLAN_TESTS_GATEWAY_API_REQUESTS_H_
#define SPARSEPLAN_TESTS_GATEWAY_API_REQUESTS_H_

#include <string>

#include "nlohmann/json.hpp"

namespace sparseplan::testing {

inline constexpr char kPlanningKey[] = "plan-key-1";
inline constexpr char kAdminKey[] = "admin-key-1";

// {"raw": {"data": <base64 of 64*64*3 bytes>, "width": 64, "height": 64, "channels": 3}}, a seeded pattern.
nlohmann::json RawImageJson(int seed);

// A RankRequest: one observation at timestep 0, K candidates of H planned steps.
nlohmann::json RankJson(int K = 4, int H = 2, const std::string& model = "default");

// A Stream's first message: {"open": {...}} for the default model.
nlohmann::json OpenSessionJson();

// A PlanRequest with a small CEM (cheap to run).
nlohmann::json PlanJson(int iterations = 2, int samples = 8);

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_GATEWAY_API_REQUESTS_H_
