#include "tests/gateway/api_requests.h"

#include <cmath>

#include "absl/strings/escaping.h"

namespace sparseplan::testing {
namespace {

constexpr int kSide = 64, kFrameskip = 5, kActionDim = 2;

nlohmann::json History() {
  return {{"observations",
           {{{"image", RawImageJson(1)}, {"proprio", {0.1, -0.2, 0.3, 0.0}}, {"timestep", "0"}}}}};
}

nlohmann::json Goal() { return {{"image", RawImageJson(2)}, {"proprio", {0.5, 0.5, -0.5, 0.0}}}; }

}  // namespace

nlohmann::json RawImageJson(int seed) {
  std::string pixels(kSide * kSide * 3, '\0');
  for (int y = 0; y < kSide; ++y)
    for (int x = 0; x < kSide; ++x)
      for (int c = 0; c < 3; ++c)
        pixels[(y * kSide + x) * 3 + c] = static_cast<char>((x * 3 + y * 5 + c * 40 + seed * 17) & 0xff);
  return {
      {"raw", {{"data", absl::Base64Escape(pixels)}, {"width", kSide}, {"height", kSide}, {"channels", 3}}}};
}

nlohmann::json RankJson(int K, int H, const std::string& model) {
  const int rows = H * kFrameskip;
  nlohmann::json values = nlohmann::json::array();
  for (int i = 0; i < K * rows * kActionDim; ++i) values.push_back(0.9 * std::sin(0.37 * i));
  return {{"model", {{"name", model}}},
          {"history", History()},
          {"goal", Goal()},
          {"candidates",
           {{"shape", {std::to_string(K), std::to_string(rows), std::to_string(kActionDim)}},
            {"values", values}}},
          {"settings", {{"dropRatio", 0.5}, {"seed", "7"}}}};
}

nlohmann::json OpenSessionJson() {
  return {{"open", {{"model", {{"name", "default"}}}, {"goal", Goal()}, {"sessionId", "drain-test"}}}};
}

nlohmann::json PlanJson(int iterations, int samples) {
  return {{"model", {{"name", "default"}}},
          {"history", History()},
          {"goal", Goal()},
          {"settings",
           {{"dropRatio", 0.5},
            {"seed", "3"},
            {"cem", {{"horizon", 2}, {"samples", samples}, {"topk", 2}, {"iterations", iterations}}}}}};
}

}  // namespace sparseplan::testing
