// End to end: the sparseplan command-line tool against the real server (health, models, rank and plan
// from image files and a JSON file of candidates, errors, admin keys, mutual TLS), and --help on every
// binary (--version and usage exit codes of all of them: tests/tools/cli_conventions_test.py).
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include "client/image_codec.h"
#include "nlohmann/json.hpp"
#include "tests/support/child_process.h"
#include "tests/support/server_process.h"
#include "tests/support/test_certificates.h"

namespace sparseplan::client::testing {
namespace {

using nlohmann::json;

// The process harness (tests/support).
using ::sparseplan::testing::CliBinary;
using ::sparseplan::testing::ReadFile;
using ::sparseplan::testing::RobotBinary;
using ::sparseplan::testing::RunResult;
using ::sparseplan::testing::RunToExit;
using ::sparseplan::testing::ServerBinary;
using ::sparseplan::testing::ServerProcess;
using ::sparseplan::testing::TempDir;
using ::sparseplan::testing::TestCertificates;

TEST(HelpTest, EveryBinaryExplainsItself) {
  for (const std::string& binary : {ServerBinary(), RobotBinary(), CliBinary()}) {
    auto r = RunToExit(binary, {"--help"}, std::chrono::seconds(10));
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->exit_code, 0) << binary;
    EXPECT_NE(r->out.find("--"), std::string::npos) << binary << ":\n" << r->out;
  }
  auto r = RunToExit(CliBinary(), {"models", "--help"}, std::chrono::seconds(10));
  ASSERT_TRUE(r.ok());
  EXPECT_NE(r->out.find("describe"), std::string::npos);
  auto version = RunToExit(CliBinary(), {"--version"}, std::chrono::seconds(10));
  ASSERT_TRUE(version.ok());
  EXPECT_EQ(version->exit_code, 0);
  EXPECT_EQ(version->out.rfind("sparseplan 0.", 0), 0u) << version->out;
  auto bad = RunToExit(RobotBinary(), {"--threshold", "2"}, std::chrono::seconds(10));
  ASSERT_TRUE(bad.ok());
  EXPECT_EQ(bad->exit_code, 2);
  EXPECT_NE(bad->err.find("--threshold"), std::string::npos) << bad->err;
}

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto s = ServerProcess::Start({.args = {"--quiet", "--api-key", "plan-key", "--admin-key", "admin-key"}});
    ASSERT_TRUE(s.ok()) << s.status();
    server_ = std::move(*s);
    WritePng(dir_.File("obs0.png"), 200);
    WritePng(dir_.File("obs1.png"), 180);
    WritePng(dir_.File("goal.png"), 40);
    // K = 3 candidates of H = 2 steps (10 actions at frameskip 5), 2-d actions.
    json candidates = json::array();
    for (int k = 0; k < 3; ++k) {
      json chunk = json::array();
      for (int t = 0; t < 10; ++t) chunk.push_back({0.1 * k, -0.05 * t});
      candidates.push_back(chunk);
    }
    std::ofstream(dir_.File("candidates.json")) << candidates.dump();
    json actions = json::array();
    for (int t = 0; t < 5; ++t) actions.push_back({0.2, 0.0});
    std::ofstream(dir_.File("actions.json")) << actions.dump();
  }

  static void WritePng(const std::string& path, uint8_t shade) {
    std::vector<uint8_t> rgb(64 * 64 * 3, shade);
    for (int i = 0; i < 64 * 20 * 3; ++i) rgb[i] = 255 - shade;
    auto png = EncodeImage(rgb, 64, 64, ImageEncoding::kPng);
    ASSERT_TRUE(png.ok());
    std::ofstream(path, std::ios::binary) << png->encoded();
  }

  RunResult Cli(std::vector<std::string> args, const std::string& key = "plan-key") {
    args.insert(args.end(), {"--target", server_->address()});
    if (!key.empty()) args.insert(args.end(), {"--api-key", key});
    auto r = RunToExit(CliBinary(), args, std::chrono::seconds(30));
    EXPECT_TRUE(r.ok()) << r.status();
    return r.ok() ? *r : RunResult{};
  }

  TempDir dir_;
  std::unique_ptr<ServerProcess> server_;
};

TEST_F(CliTest, HealthAndModels) {
  RunResult r = Cli({"health"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "SERVING\n");
  r = Cli({"models", "list", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json list = json::parse(r.out);
  ASSERT_EQ(list["models"].size(), 1u);
  EXPECT_EQ(list["models"][0]["name"], "default");
  EXPECT_EQ(list["models"][0]["frameskip"], 5);
  r = Cli({"models", "describe", "default"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("default v1  READY"), std::string::npos) << r.out;
  // A model version is --model-version (--version is the program's own).
  r = Cli({"models", "describe", "default", "--model-version", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("default v1  READY"), std::string::npos) << r.out;
  r = Cli({"models", "describe", "default", "--model-version", "7"});
  EXPECT_EQ(r.exit_code, 1) << r.out;
  r = Cli({"models", "describe", "nosuch"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("NOT_FOUND"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("model.name"), std::string::npos) << r.err;
  // Admin calls need the admin key.
  r = Cli({"models", "unload", "default"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("PERMISSION_DENIED"), std::string::npos) << r.err;
  // Health answers without a key (probes); the APIs do not.
  EXPECT_EQ(Cli({"health"}, "").exit_code, 0);
  r = Cli({"models", "list"}, "wrong-key");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("API key"), std::string::npos) << r.err;
}

TEST_F(CliTest, RankFromImageFilesAndCandidatesJson) {
  RunResult r = Cli({"rank", "--image", dir_.File("obs0.png"), "--goal", dir_.File("goal.png"),
                     "--candidates", dir_.File("candidates.json"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json j = json::parse(r.out);
  ASSERT_EQ(j["ranked"].size(), 3u);
  EXPECT_LE(j["ranked"][0]["cost"].get<double>(), j["ranked"][1]["cost"].get<double>());
  EXPECT_EQ(j["best"]["candidate_index"], j["ranked"][0]["index"]);
  EXPECT_EQ(j["best"]["actions"]["values"].size(), 20u);
  // The table form, with two history frames and the actions between them.
  r = Cli({"rank", "--image", dir_.File("obs0.png"), "--image", dir_.File("obs1.png"), "--executed-actions",
           dir_.File("actions.json"), "--proprio", "1,1,0,0", "--proprio", "1.5,1,0,0", "--goal",
           dir_.File("goal.png"), "--candidates", dir_.File("candidates.json"), "--drop-ratio", "0.25"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("rank  candidate  cost"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("from timestep 5"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("drop ratio 0.25"), std::string::npos) << r.out;
}

TEST_F(CliTest, PlanWithCem) {
  RunResult r = Cli({"plan", "--image", dir_.File("obs0.png"), "--goal", dir_.File("goal.png"), "--horizon",
                     "2", "--samples", "12", "--topk", "3", "--iterations", "2", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["iteration_best_costs"].size(), 2u);
  EXPECT_EQ(j["chunk"]["actions"]["values"].size(), 20u);
  EXPECT_EQ(j["chunk"]["candidate_index"], -1);
}

TEST_F(CliTest, BadInputsNameTheFieldOrFlag) {
  // Chunks of 7 actions are not a multiple of frameskip: the server names the field.
  std::ofstream(dir_.File("bad.json")) << R"({"shape": [1, 7, 2], "values": [0,0,0,0,0,0,0,0,0,0,0,0,0,0]})";
  RunResult r = Cli({"rank", "--image", dir_.File("obs0.png"), "--goal", dir_.File("goal.png"),
                     "--candidates", dir_.File("bad.json")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("INVALID_ARGUMENT"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("candidates.shape[1]"), std::string::npos) << r.err;
  r = Cli({"rank", "--image", dir_.File("obs0.png"), "--image", dir_.File("obs1.png"), "--goal",
           dir_.File("goal.png"), "--candidates", dir_.File("candidates.json")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--executed-actions"), std::string::npos) << r.err;
  r = Cli({"plan", "--image", dir_.File("candidates.json"), "--goal", dir_.File("goal.png")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--image #1"), std::string::npos) << r.err;
}

TEST(CliTlsTest, MutualTls) {
  TestCertificates dir;
  const absl::Status made = dir.Make();
  ASSERT_TRUE(made.ok()) << made;
  auto server = ServerProcess::Start(
      {.args = {"--quiet", "--tls-cert", dir.File("server.pem"), "--tls-key", dir.File("server.key"),
                "--tls-client-ca", dir.File("ca.pem"), "--tls-require-client-cert"}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto ok = RunToExit(CliBinary(),
                      {"health", "--target", (*server)->address(), "--tls-ca", dir.File("ca.pem"),
                       "--tls-cert", dir.File("client.pem"), "--tls-key", dir.File("client.key")},
                      std::chrono::seconds(30));
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(ok->exit_code, 0) << ok->err;
  EXPECT_EQ(ok->out, "SERVING\n");
  auto anonymous = RunToExit(
      CliBinary(),
      {"health", "--target", (*server)->address(), "--tls-ca", dir.File("ca.pem"), "--deadline-s", "3"},
      std::chrono::seconds(30));
  ASSERT_TRUE(anonymous.ok());
  EXPECT_EQ(anonymous->exit_code, 1);
  EXPECT_NE(anonymous->err.find("UNAVAILABLE"), std::string::npos) << anonymous->err;
}

}  // namespace
}  // namespace sparseplan::client::testing
