// End to end: the real sparseplan-robot drives PointMaze against the real sparseplan-server on
// loopback, with server CEM and with proposals; the server is SIGKILLed and restarted mid-episode and
// the robot resumes without executing any timestep twice; TLS with an API key works and a wrong key fails
// fast with a message about the key.
#include <gtest/gtest.h>
#include <signal.h>

#include <cstdlib>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <thread>

#include "nlohmann/json.hpp"
#include "tests/support/child_process.h"
#include "tests/support/server_process.h"
#include "tests/support/test_certificates.h"
#include "tests/support/wait_until.h"

namespace sparseplan::client::testing {
namespace {

using nlohmann::json;

// The process harness (tests/support).
using ::sparseplan::testing::ChildProcess;
using ::sparseplan::testing::ReadFile;
using ::sparseplan::testing::RobotBinary;
using ::sparseplan::testing::RunToExit;
using ::sparseplan::testing::ServerProcess;
using ::sparseplan::testing::TempDir;
using ::sparseplan::testing::TestCertificates;

// Small, fast planning: the default model is small and the machine shared.
const std::vector<std::string> kFastPlanning = {"--horizon", "2", "--samples",    "12",
                                                "--topk",    "3", "--iterations", "2"};

std::vector<std::string> RobotArgs(const std::string& target, std::vector<std::string> extra) {
  std::vector<std::string> args = {"--target", target, "--env", "pointmaze", "--fps", "40", "--json"};
  args.insert(args.end(), kFastPlanning.begin(), kFastPlanning.end());
  args.insert(args.end(), extra.begin(), extra.end());
  return args;
}

// Timesteps per episode from an --action-log file.
std::map<int, std::vector<int64_t>> LoggedTimesteps(const std::string& path) {
  std::map<int, std::vector<int64_t>> out;
  std::istringstream in(ReadFile(path));
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    int episode;
    int64_t t;
    fields >> episode >> t;
    out[episode].push_back(t);
  }
  return out;
}

void ExpectEachTimestepOnce(const std::vector<int64_t>& timesteps, int64_t steps) {
  ASSERT_EQ(static_cast<int64_t>(timesteps.size()), steps);
  for (int64_t i = 0; i < steps; ++i) ASSERT_EQ(timesteps[i], i) << "timestep executed out of order or twice";
}

json ParseJson(const std::string& text) {
  json j = json::parse(text, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << text;
  return j;
}

TEST(RobotE2eTest, CemEpisodesComplete) {
  auto server = ServerProcess::Start({.args = {"--quiet"}});
  ASSERT_TRUE(server.ok()) << server.status();
  TempDir dir;
  auto r = RunToExit(RobotBinary(),
                     RobotArgs((*server)->address(), {"--episodes", "2", "--steps", "40", "--drop-ratio",
                                                      "0.5", "--action-log", dir.File("a.tsv")}),
                     std::chrono::seconds(60));
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->exit_code, 0) << r->err;
  json j = ParseJson(r->out);
  ASSERT_EQ(j["episodes"].size(), 2u);
  EXPECT_EQ(j["summary"]["episodes"], 2);
  for (const json& e : j["episodes"]) {
    EXPECT_EQ(e["steps"], 40);
    EXPECT_TRUE(e["success"].is_boolean());
    EXPECT_GT(e["chunks"].get<int>(), 1);
    EXPECT_EQ(e["ranked_chunks"], 0);  // CEM chunks
    EXPECT_GT(e["latency_ms"]["p50"].get<double>(), 0.0);
    EXPECT_GT(e["server_total_ms"]["p50"].get<double>(), 0.0);
    EXPECT_NEAR(e["drop_ratio"].get<double>(), 0.5, 1e-6);
    EXPECT_EQ(e["reconnects"], 0);
  }
  auto logged = LoggedTimesteps(dir.File("a.tsv"));
  ASSERT_EQ(logged.size(), 2u);
  for (auto& [episode, timesteps] : logged) ExpectEachTimestepOnce(timesteps, 40);
}

// Default flags: every observation after the first asks for its plan within the time its queue lasts,
// and the server picks the drop ratio (and CEM iterations) to fit.
TEST(RobotE2eTest, DefaultFlagsLetTheServerFitTheQueueBudget) {
  auto server = ServerProcess::Start({.args = {"--quiet"}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto r = RunToExit(RobotBinary(), RobotArgs((*server)->address(), {"--episodes", "1", "--steps", "40"}),
                     std::chrono::seconds(60));
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->exit_code, 0) << r->err;
  json j = ParseJson(r->out);
  ASSERT_EQ(j["episodes"].size(), 1u);
  const json& e = j["episodes"][0];
  EXPECT_EQ(e["steps"], 40);
  EXPECT_TRUE(e["reached"].is_boolean());
  EXPECT_GE(e["drop_ratio"].get<double>(), 0.0);
  EXPECT_LE(e["drop_ratio"].get<double>(), 0.9 + 1e-6);
  EXPECT_TRUE(j["summary"]["reached"].is_number());
}

// Noise-free expert proposals: every candidate is the expert's own chunk, so whatever the (random-weight)
// model ranks first, the robot replays the expert open-loop between observations. That reaches the goal
// only if every chunk row lands on exactly its timestep: a check of the numbering end to end.
TEST(RobotE2eTest, ProposalEpisodesExecuteTheBestRankedCandidate) {
  auto server = ServerProcess::Start({.args = {"--quiet"}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto r =
      RunToExit(RobotBinary(),
                RobotArgs((*server)->address(), {"--episodes", "2", "--steps", "100", "--proposals", "expert",
                                                 "--candidates", "6", "--proposal-noise", "0"}),
                std::chrono::seconds(60));
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->exit_code, 0) << r->err;
  json j = ParseJson(r->out);
  EXPECT_EQ(j["proposals"], "expert");
  for (const json& e : j["episodes"]) {
    EXPECT_EQ(e["steps"], 100);
    EXPECT_GT(e["chunks"].get<int>(), 1);
    EXPECT_EQ(e["ranked_chunks"], e["chunks"]);  // every chunk is a ranked proposal
    EXPECT_EQ(e["proposals_failed"], 0);
    EXPECT_TRUE(e["success"].get<bool>()) << e.dump();
  }
}

struct LogLine {
  int episode = 0;
  int64_t timestep = 0;
  std::string source;
  int64_t chunk_observation = -1;
};

std::vector<LogLine> ReadLog(const std::string& path) {
  std::vector<LogLine> out;
  std::istringstream in(ReadFile(path));
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    LogLine l;
    std::istringstream fields(line);
    if (fields >> l.episode >> l.timestep >> l.source >> l.chunk_observation) out.push_back(l);
  }
  return out;
}

// Waits (up to `timeout`) until `done` holds for the action log.
bool WaitForLog(const std::string& path, std::chrono::seconds timeout,
                const std::function<bool(const std::vector<LogLine>&)>& done) {
  return ::sparseplan::testing::WaitUntil(
      timeout, [&] { return done(ReadLog(path)); }, std::chrono::milliseconds(10));
}

TEST(RobotE2eTest, ServerKilledAndRestartedMidEpisodeAndNoActionRunsTwice) {
  auto server = ServerProcess::Start({});
  ASSERT_TRUE(server.ok()) << server.status();
  const int port = (*server)->grpc_port();
  TempDir dir;
  const std::string log = dir.File("actions.tsv");
  // A long episode that the test ends (SIGTERM) once the robot plans with the restarted server.
  auto robot = ChildProcess::Start(
      {.binary = RobotBinary(),
       .args = RobotArgs((*server)->address(),
                         {"--episodes", "1", "--steps", "4000", "--action-log", log, "--session-prefix",
                          "resume-test", "--reconnect-timeout-s", "30"}),
       .log_dir = dir.path(),
       .name = "robot"});
  ASSERT_TRUE(robot.ok()) << robot.status();
  ASSERT_TRUE(WaitForLog(log, std::chrono::seconds(30), [](const auto& l) { return l.size() >= 40; }))
      << (*robot)->Stderr();
  (*server)->Signal(SIGKILL);
  ASSERT_TRUE((*server)->WaitExit(std::chrono::seconds(5)).has_value());
  const int64_t killed_at = ReadLog(log).back().timestep;
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  auto restarted = ServerProcess::Start({.listen = "127.0.0.1:" + std::to_string(port)});
  ASSERT_TRUE(restarted.ok()) << restarted.status();
  // Resumed: actions from chunks planned after the restart, then a few more.
  ASSERT_TRUE(WaitForLog(log, std::chrono::seconds(30), [killed_at](const auto& l) {
    int after = 0;
    for (const LogLine& x : l) after += x.source == "chunk" && x.chunk_observation > killed_at;
    return after >= 20;
  })) << (*robot)->Stderr();
  (*robot)->Signal(SIGTERM);  // ends the episode early; the summary is still printed
  auto code = (*robot)->Wait(std::chrono::seconds(20));
  ASSERT_TRUE(code.has_value()) << "robot still running:\n" << (*robot)->Stderr();
  EXPECT_EQ(*code, 130) << (*robot)->Stderr();
  json j = ParseJson((*robot)->Stdout());
  const json& e = j["episodes"][0];
  EXPECT_GE(e["reconnects"].get<int>(), 1) << e.dump();
  const std::vector<LogLine> lines = ReadLog(log);
  EXPECT_EQ(e["steps"].get<int64_t>(), static_cast<int64_t>(lines.size()));
  std::vector<int64_t> timesteps;
  for (const LogLine& x : lines) timesteps.push_back(x.timestep);
  ExpectEachTimestepOnce(timesteps, static_cast<int64_t>(lines.size()));
  // The restarted server served the resumed session (the same id, re-opened with goal and history).
  const std::string restarted_log = (*restarted)->Log();
  EXPECT_NE(restarted_log.find("\"session\":\"resume-test-0-0\""), std::string::npos) << restarted_log;
}

TEST(RobotE2eTest, TlsWithApiKeyWorksAndAWrongKeyFailsFast) {
  TestCertificates certs;
  const absl::Status made = certs.Make();
  ASSERT_TRUE(made.ok()) << made;
  auto server = ServerProcess::Start({.args = {"--quiet", "--tls-cert", certs.File("server.pem"), "--tls-key",
                                               certs.File("server.key"), "--api-key", "k-right"}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto ok = RunToExit(RobotBinary(),
                      RobotArgs((*server)->address(), {"--episodes", "1", "--steps", "20", "--tls-ca",
                                                       certs.File("ca.pem"), "--api-key", "k-right"}),
                      std::chrono::seconds(60));
  ASSERT_TRUE(ok.ok()) << ok.status();
  ASSERT_EQ(ok->exit_code, 0) << ok->err;
  EXPECT_EQ(ParseJson(ok->out)["episodes"][0]["steps"], 20);

  for (const std::vector<std::string>& key :
       {std::vector<std::string>{"--api-key", "k-wrong"}, std::vector<std::string>{}}) {
    std::vector<std::string> extra = {"--episodes", "1", "--steps", "20", "--tls-ca", certs.File("ca.pem")};
    extra.insert(extra.end(), key.begin(), key.end());
    auto bad = RunToExit(RobotBinary(), RobotArgs((*server)->address(), extra), std::chrono::seconds(30));
    ASSERT_TRUE(bad.ok()) << bad.status();
    EXPECT_NE(bad->exit_code, 0);
    EXPECT_LT(bad->seconds, 5.0);
    EXPECT_NE(bad->err.find("API key"), std::string::npos) << bad->err;
    EXPECT_NE(bad->err.find("UNAUTHENTICATED"), std::string::npos) << bad->err;
  }
  // Plaintext against the TLS port fails too, quickly and without hanging.
  auto plain =
      RunToExit(RobotBinary(), RobotArgs((*server)->address(), {"--episodes", "1", "--api-key", "k-right"}),
                std::chrono::seconds(30));
  ASSERT_TRUE(plain.ok()) << plain.status();
  EXPECT_NE(plain->exit_code, 0);
  EXPECT_LT(plain->seconds, 15.0);
}

TEST(RobotE2eTest, UnreachableServerFailsWithAClearMessage) {
  auto r = RunToExit(RobotBinary(), RobotArgs("127.0.0.1:1", {"--episodes", "1"}), std::chrono::seconds(30));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->exit_code, 1);
  EXPECT_NE(r->err.find("UNAVAILABLE"), std::string::npos) << r->err;
  EXPECT_NE(r->err.find("127.0.0.1:1"), std::string::npos) << r->err;
}

}  // namespace
}  // namespace sparseplan::client::testing
