// ParseServerFlags and ReadKeyFile in process: the binary's defaults, a --config file, flags winning over
// it, errors that name the flag or key, the key files; and the binary's exit status for a usage error.
#include "server/server_flags.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "tests/support/server_process.h"

namespace sparseplan::server {
namespace {

using ::testing::HasSubstr;

// A file under the test's temporary folder holding `text`; returns its path.
std::string WriteFile(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/server_flags_test_" + name;
  std::ofstream(path) << text;
  return path;
}

absl::StatusOr<ServerCommand> Parse(std::vector<std::string> args) {
  args.insert(args.begin(), "sparseplan-server");
  return ParseServerFlags(args, DefaultServerFlags());
}

// The flags a command line gives; fails the test on an error or a help request.
ServerFlags FlagsOf(const std::vector<std::string>& args) {
  auto command = Parse(args);
  EXPECT_TRUE(command.ok()) << command.status();
  if (!command.ok()) return {};
  EXPECT_EQ(command->help, "");
  return command->flags;
}

std::string ErrorOf(const std::vector<std::string>& args) {
  auto command = Parse(args);
  EXPECT_FALSE(command.ok());
  if (command.ok()) return "";
  EXPECT_EQ(command.status().code(), absl::StatusCode::kInvalidArgument) << command.status();
  return std::string(command.status().message());
}

TEST(ServerFlagsTest, DefaultsAreTheOptionsOwnWithTheMetricsEndpointOn) {
  const ServerFlags f = FlagsOf({});
  const ServerOptions defaults;
  EXPECT_EQ(f.options.listen, defaults.listen);
  EXPECT_EQ(f.options.metrics_listen, "127.0.0.1:9464");
  EXPECT_EQ(f.options.http_listen, "");
  EXPECT_EQ(f.options.http_threads, defaults.http_threads);
  EXPECT_EQ(f.options.compute_threads, 0);
  EXPECT_TRUE(f.options.batcher.enabled);
  EXPECT_TRUE(f.options.models.calibrate);
  EXPECT_TRUE(f.options.log_requests);
  EXPECT_DOUBLE_EQ(f.options.batcher.max_chunk_seconds, defaults.batcher.max_chunk_seconds);
  EXPECT_EQ(f.options.sessions.idle_timeout, defaults.sessions.idle_timeout);
  EXPECT_EQ(f.options.drain_grace, defaults.drain_grace);
  EXPECT_EQ(f.options.drain_delay, defaults.drain_delay);
  EXPECT_EQ(f.options.max_message_bytes, defaults.max_message_bytes);
  EXPECT_TRUE(f.options.auth.planning_keys.empty());
  EXPECT_TRUE(f.options.auth.admin_keys.empty());
  EXPECT_EQ(f.port_file, "");
  EXPECT_EQ(f.http_port_file, "");
  EXPECT_EQ(f.metrics_port_file, "");
}

TEST(ServerFlagsTest, FlagsSetOptionsInTheirUnits) {
  const ServerFlags f = FlagsOf({"--listen",
                                 "127.0.0.1:0",
                                 "--port-file",
                                 "p",
                                 "--no-batching",
                                 "--no-calibrate",
                                 "--quiet",
                                 "--max-chunk-ms",
                                 "20",
                                 "--session-idle-timeout-s",
                                 "7.5",
                                 "--drain-grace-s",
                                 "3",
                                 "--drain-delay-s=0.5",
                                 "--api-key",
                                 "a",
                                 "--api-key",
                                 "b",
                                 "--admin-key",
                                 "root",
                                 "--metrics-listen",
                                 ""});
  EXPECT_EQ(f.options.listen, "127.0.0.1:0");
  EXPECT_EQ(f.port_file, "p");
  EXPECT_FALSE(f.options.batcher.enabled);
  EXPECT_FALSE(f.options.models.calibrate);
  EXPECT_FALSE(f.options.log_requests);
  EXPECT_DOUBLE_EQ(f.options.batcher.max_chunk_seconds, 0.02);
  EXPECT_EQ(f.options.sessions.idle_timeout, absl::Milliseconds(7500));
  EXPECT_EQ(f.options.drain_grace, absl::Seconds(3));
  EXPECT_EQ(f.options.drain_delay, absl::Milliseconds(500));
  EXPECT_EQ(f.options.auth.planning_keys, (std::set<std::string>{"a", "b"}));
  EXPECT_EQ(f.options.auth.admin_keys, (std::set<std::string>{"root"}));
  EXPECT_EQ(f.options.metrics_listen, "");
}

TEST(ServerFlagsTest, ConfigFileSuppliesValues) {
  const std::string config = WriteFile("config.json", R"({
    "listen": "127.0.0.1:6000", "http-listen": "127.0.0.1:6001", "http-threads": 4, "no-calibrate": true,
    "quiet": false, "api-key": ["k1", "k2"], "drain-delay-s": 5, "max-chunk-ms": 10.5})");
  const ServerFlags f = FlagsOf({"--config", config});
  EXPECT_EQ(f.options.listen, "127.0.0.1:6000");
  EXPECT_EQ(f.options.http_listen, "127.0.0.1:6001");
  EXPECT_EQ(f.options.http_threads, 4);
  EXPECT_FALSE(f.options.models.calibrate);
  EXPECT_TRUE(f.options.log_requests);  // false: the flag is not given
  EXPECT_EQ(f.options.auth.planning_keys, (std::set<std::string>{"k1", "k2"}));
  EXPECT_EQ(f.options.drain_delay, absl::Seconds(5));
  EXPECT_DOUBLE_EQ(f.options.batcher.max_chunk_seconds, 0.0105);
}

TEST(ServerFlagsTest, FlagsOverrideTheConfigFile) {
  const std::string config =
      WriteFile("override.json", R"({"listen": "127.0.0.1:6000", "threads": 3, "api-key": ["from-config"]})");
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"--listen", "127.0.0.1:7000", "--config", config, "--api-key", "from-flag"},
        std::vector<std::string>{"--config=" + config, "--listen=127.0.0.1:7000", "--api-key=from-flag"}}) {
    const ServerFlags f = FlagsOf(args);
    EXPECT_EQ(f.options.listen, "127.0.0.1:7000");
    EXPECT_EQ(f.options.compute_threads, 3);  // from the config: not on the command line
    EXPECT_EQ(f.options.auth.planning_keys, (std::set<std::string>{"from-flag"}));
  }
}

TEST(ServerFlagsTest, BadValuesNameTheFlag) {
  EXPECT_THAT(ErrorOf({"--threads", "9999"}), HasSubstr("--threads"));
  EXPECT_THAT(ErrorOf({"--threads", "many"}), HasSubstr("--threads"));
  EXPECT_THAT(ErrorOf({"--http-threads", "0"}), HasSubstr("--http-threads"));
  EXPECT_THAT(ErrorOf({"--drain-grace-s", "-1"}), HasSubstr("--drain-grace-s"));
  EXPECT_THAT(ErrorOf({"--no-such-flag"}), HasSubstr("--no-such-flag"));
  EXPECT_THAT(ErrorOf({"--http-port-file", "x"}), HasSubstr("--http-port-file needs --http-listen"));
  EXPECT_THAT(ErrorOf({"--metrics-listen", "", "--metrics-port-file", "x"}),
              HasSubstr("--metrics-port-file needs --metrics-listen"));
}

TEST(ServerFlagsTest, BadConfigFilesNameTheKeyOrTheFile) {
  const std::string range = WriteFile("range.json", R"({"max-sessions": 0})");
  std::string message = ErrorOf({"--config", range});
  EXPECT_THAT(message, HasSubstr("--config"));
  EXPECT_THAT(message, HasSubstr("--max-sessions"));
  EXPECT_THAT(ErrorOf({"--config", WriteFile("unknown.json", R"({"listen": "127.0.0.1:0", "bogus": 1})")}),
              HasSubstr("--config: unknown key 'bogus'"));
  EXPECT_THAT(ErrorOf({"--config", WriteFile("nested.json", R"({"config": "other.json"})")}),
              HasSubstr("--config: unknown key 'config'"));
  const std::string array = WriteFile("array.json", "[1, 2]");
  EXPECT_THAT(ErrorOf({"--config", array}), HasSubstr("--config: '" + array + "' is not a JSON object"));
  const std::string broken = WriteFile("broken.json", R"({"listen": )");
  EXPECT_THAT(ErrorOf({"--config", broken}), HasSubstr("is not a JSON object"));
  EXPECT_THAT(ErrorOf({"--config", "/nonexistent/server.json"}),
              HasSubstr("--config: cannot read '/nonexistent/server.json'"));
}

TEST(ServerFlagsTest, HelpListsTheFlagsAndTheExitStatus) {
  auto command = Parse({"--listen", "127.0.0.1:0", "--help"});
  ASSERT_TRUE(command.ok()) << command.status();
  EXPECT_THAT(command->help, HasSubstr("Usage: sparseplan-server"));
  EXPECT_THAT(command->help, HasSubstr("--api-key-file"));
  EXPECT_THAT(command->help, HasSubstr("--max-chunk-ms FLOAT:FLOAT in [0 - 60000]=50"));
  EXPECT_THAT(command->help, HasSubstr("Exit status"));
}

TEST(ReadKeyFileTest, OneKeyALineWithoutCommentsOrTrailingSpace) {
  const std::string path = WriteFile("keys", "# planning keys\nalpha\n\nbeta  \r\ngamma\r\n#delta\n");
  auto keys = ReadKeyFile(path, "--api-key-file");
  ASSERT_TRUE(keys.ok()) << keys.status();
  EXPECT_EQ(*keys, (std::vector<std::string>{"alpha", "beta", "gamma"}));
}

TEST(ReadKeyFileTest, UnreadableFileNamesTheFlagAndThePath) {
  auto keys = ReadKeyFile("/nonexistent/keys", "--admin-key-file");
  ASSERT_FALSE(keys.ok());
  EXPECT_EQ(keys.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(keys.status().message(), "--admin-key-file: cannot read key file '/nonexistent/keys'");
}

TEST(ReadKeyFileTest, KeyFilesJoinTheKeysGivenAsFlags) {
  const std::string planning = WriteFile("planning-keys", "p1\np2\n");
  const std::string admin = WriteFile("admin-keys", "a1\n");
  const ServerFlags f = FlagsOf(
      {"--api-key", "p0", "--api-key-file", planning, "--admin-key-file", admin, "--admin-key", "a0"});
  EXPECT_EQ(f.options.auth.planning_keys, (std::set<std::string>{"p0", "p1", "p2"}));
  EXPECT_EQ(f.options.auth.admin_keys, (std::set<std::string>{"a0", "a1"}));
  EXPECT_THAT(ErrorOf({"--api-key-file", "/nonexistent/keys"}),
              HasSubstr("--api-key-file: cannot read key file"));
}

// The binary: usage errors exit 2 (CLI11's own codes, 105-115, are not used), --help exits 0. Through the
// test harness, so a usage error that regressed into a serving server fails within 30 s instead of hanging.
int ExitStatusOf(const std::vector<std::string>& args) {
  auto status = sparseplan::testing::RunServerToExit(args, nullptr, std::chrono::seconds(30));
  EXPECT_TRUE(status.ok()) << status.status();
  return status.value_or(-1);
}

TEST(ServerBinaryTest, UsageErrorsExitTwoAndHelpExitsZero) {
  EXPECT_EQ(ExitStatusOf({"--help"}), 0);
  EXPECT_EQ(ExitStatusOf({"--no-such-flag"}), 2);
  EXPECT_EQ(ExitStatusOf({"--threads", "9999"}), 2);
  EXPECT_EQ(ExitStatusOf({"--threads", "many"}), 2);
  EXPECT_EQ(ExitStatusOf({"--config", "/nonexistent/server.json"}), 2);
  EXPECT_EQ(ExitStatusOf({"--api-key-file", "/nonexistent/keys"}), 2);
}

}  // namespace
}  // namespace sparseplan::server
