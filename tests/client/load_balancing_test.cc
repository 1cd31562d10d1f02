// Client-side load balancing against two real sparseplan-server replicas on loopback, reached through one
// multi-address target (as a headless Kubernetes Service resolves to every pod): round_robin (the
// default) spreads Rank calls and Planner.Stream sessions over both, pick_first sends them all to one,
// and a robot whose replica is killed mid-episode resumes its stream on the other.
#include <signal.h>

#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "client/planner_client.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "tests/gateway/http_client.h"
#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"
#include "tests/support/wait_until.h"

namespace sparseplan::client {
namespace {

using ::sparseplan::testing::ChildProcess;
using ::sparseplan::testing::Get;
using ::sparseplan::testing::ReadFile;
using ::sparseplan::testing::RobotBinary;
using ::sparseplan::testing::ServerProcess;
using ::sparseplan::testing::TempDir;
using ::sparseplan::testing::WaitUntil;

// Two replicas of the default model, each on its own free port.
struct Replicas {
  std::unique_ptr<ServerProcess> a, b;
  // The target a client of both uses: gRPC's ipv4 scheme with both addresses.
  std::string target() const { return absl::StrCat("ipv4:", a->address(), ",", b->address()); }
};

Replicas StartReplicas() {
  Replicas r;
  auto a = ServerProcess::Start({.threads = 1});
  auto b = ServerProcess::Start({.threads = 1});
  EXPECT_TRUE(a.ok()) << a.status();
  EXPECT_TRUE(b.ok()) << b.status();
  if (a.ok()) r.a = std::move(*a);
  if (b.ok()) r.b = std::move(*b);
  return r;
}

// Calls of `method` a server has logged (one JSON line per finished call).
int LoggedCalls(const ServerProcess& server, const std::string& method) {
  return static_cast<int>(server.LogLines({absl::StrCat(R"("method":")", method, R"(")")}).size());
}

// A gauge's value on a server's /metrics (-1 when absent).
double Gauge(const ServerProcess& server, const std::string& name) {
  const std::string text = Get(server.metrics_url("/metrics")).body;
  for (size_t at = text.find(name + " "); at != std::string::npos; at = text.find(name + " ", at + 1)) {
    if (at != 0 && text[at - 1] != '\n') continue;
    const size_t start = at + name.size() + 1;
    double value = -1;
    if (absl::SimpleAtod(text.substr(start, text.find('\n', start) - start), &value)) return value;
  }
  return -1;
}

std::unique_ptr<PlannerClient> ClientOf(const std::string& target, const std::string& balancing) {
  PlannerClientOptions o;
  o.target = target;
  o.load_balancing = balancing;
  auto client = PlannerClient::Create(o);
  EXPECT_TRUE(client.ok()) << client.status();
  return client.ok() ? std::move(*client) : nullptr;
}

// Rank calls until each replica has answered at least one (both subchannels are then connected),
// at most `limit` calls.
void WarmUp(PlannerClient& client, const Replicas& r, int limit) {
  for (int i = 0; i < limit && (LoggedCalls(*r.a, "Rank") == 0 || LoggedCalls(*r.b, "Rank") == 0); ++i) {
    ASSERT_TRUE(client.Rank(sparseplan::testing::MakeRankRequest(4, 2)).ok());
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

// Sends `calls` Rank calls one after another; how many of them each replica logged.
std::pair<int, int> RankCalls(PlannerClient& client, const Replicas& r, int calls) {
  const int a0 = LoggedCalls(*r.a, "Rank"), b0 = LoggedCalls(*r.b, "Rank");
  for (int i = 0; i < calls; ++i) {
    EXPECT_TRUE(client.Rank(sparseplan::testing::MakeRankRequest(4, 2)).ok());
  }
  // The log line is written after the reply: give the last one a moment.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  return {LoggedCalls(*r.a, "Rank") - a0, LoggedCalls(*r.b, "Rank") - b0};
}

TEST(LoadBalancingTest, RoundRobinSpreadsRankCallsOverBothReplicas) {
  Replicas r = StartReplicas();
  ASSERT_TRUE(r.a && r.b);
  auto client = ClientOf(r.target(), "round_robin");
  ASSERT_TRUE(client);
  WarmUp(*client, r, 50);
  ASSERT_GE(LoggedCalls(*r.a, "Rank"), 1);
  ASSERT_GE(LoggedCalls(*r.b, "Rank"), 1);
  constexpr int kCalls = 10;
  const auto [a, b] = RankCalls(*client, r, kCalls);
  EXPECT_EQ(a + b, kCalls);
  // Round robin over two ready replicas alternates: 5 and 5.
  EXPECT_EQ(a, kCalls / 2) << "replica a " << a << ", replica b " << b;
  EXPECT_EQ(b, kCalls / 2);
}

TEST(LoadBalancingTest, PickFirstSendsEveryCallToOneReplica) {
  Replicas r = StartReplicas();
  ASSERT_TRUE(r.a && r.b);
  auto client = ClientOf(r.target(), "pick_first");
  ASSERT_TRUE(client);
  constexpr int kCalls = 6;
  const auto [a, b] = RankCalls(*client, r, kCalls);
  EXPECT_EQ(a + b, kCalls);
  EXPECT_TRUE(a == 0 || b == 0) << "replica a " << a << ", replica b " << b;
}

TEST(LoadBalancingTest, RoundRobinSpreadsStreamsOverBothReplicas) {
  Replicas r = StartReplicas();
  ASSERT_TRUE(r.a && r.b);
  auto client = ClientOf(r.target(), "round_robin");
  ASSERT_TRUE(client);
  WarmUp(*client, r, 50);
  constexpr int kStreams = 4;
  for (int i = 0; i < kStreams; ++i) {
    auto context = client->MakeStreamContext(absl::Seconds(60));
    auto stream = client->Stream(context.get());
    v1::StreamRequest open;
    *open.mutable_open() = sparseplan::testing::MakeOpenSession(absl::StrCat("lb-", i), 8, 1, 2);
    v1::StreamResponse response;
    ASSERT_TRUE(stream->Write(open));
    ASSERT_TRUE(stream->Read(&response));
    ASSERT_TRUE(stream->Write(sparseplan::testing::MakeStreamObservation(0, 0, i)));
    ASSERT_TRUE(stream->Read(&response));
    ASSERT_TRUE(response.has_chunk()) << response.DebugString();
    ASSERT_TRUE(stream->WritesDone());
    ASSERT_TRUE(stream->Finish().ok());
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const int a = LoggedCalls(*r.a, "Stream"), b = LoggedCalls(*r.b, "Stream");
  EXPECT_EQ(a + b, kStreams);
  EXPECT_EQ(a, kStreams / 2) << "replica a " << a << ", replica b " << b;
  EXPECT_EQ(b, kStreams / 2);
}

// Timesteps the robot executed so far (its --action-log, one line per action).
int LoggedActions(const std::string& path) {
  const std::string log = ReadFile(path);
  int lines = 0;
  for (size_t at = 0; (at = log.find('\n', at)) != std::string::npos; ++at) ++lines;
  return lines;
}

TEST(LoadBalancingTest, RobotStreamResumesOnTheOtherReplicaWhenItsReplicaDies) {
  Replicas r = StartReplicas();
  ASSERT_TRUE(r.a && r.b);
  TempDir dir;
  const std::string log = dir.File("actions.tsv");
  auto robot = ChildProcess::Start(
      {.binary = RobotBinary(),
       .args = {"--target", r.target(),     "--env", "pointmaze",        "--fps",    "40",
                "--json",   "--horizon",    "2",     "--samples",        "12",       "--topk",
                "3",        "--iterations", "2",     "--episodes",       "1",        "--steps",
                "4000",     "--action-log", log,     "--session-prefix", "lb-robot", "--reconnect-timeout-s",
                "30"},
       .log_dir = dir.path(),
       .name = "robot"});
  ASSERT_TRUE(robot.ok()) << robot.status();
  ASSERT_TRUE(WaitUntil(std::chrono::seconds(30), [&] { return LoggedActions(log) >= 40; }))
      << (*robot)->Stderr();
  // The replica holding the session (one Stream session in its store) dies.
  const bool on_a = Gauge(*r.a, "sparseplan_active_sessions") == 1;
  ServerProcess& holder = on_a ? *r.a : *r.b;
  ServerProcess& other = on_a ? *r.b : *r.a;
  ASSERT_EQ(Gauge(holder, "sparseplan_active_sessions"), 1);
  ASSERT_EQ(Gauge(other, "sparseplan_active_sessions"), 0);
  holder.Signal(SIGKILL);
  ASSERT_TRUE(holder.WaitExit(std::chrono::seconds(5)).has_value());
  const int killed_at = LoggedActions(log);
  // The robot goes on with the other replica: the session is re-opened there and new actions arrive.
  ASSERT_TRUE(WaitUntil(std::chrono::seconds(30), [&] {
    return Gauge(other, "sparseplan_active_sessions") == 1 && LoggedActions(log) >= killed_at + 40;
  })) << (*robot)->Stderr();
  (*robot)->Signal(SIGTERM);  // ends the episode early; the summary is still printed
  auto code = (*robot)->Wait(std::chrono::seconds(20));
  ASSERT_TRUE(code.has_value()) << "robot still running:\n" << (*robot)->Stderr();
  EXPECT_EQ(*code, 130) << (*robot)->Stderr();
  const nlohmann::json report = nlohmann::json::parse((*robot)->Stdout(), nullptr, false);
  ASSERT_FALSE(report.is_discarded()) << (*robot)->Stdout();
  EXPECT_GE(report["episodes"][0]["reconnects"].get<int>(), 1) << report.dump();
  // The surviving replica served the resumed session (the same id, re-opened with goal and history).
  EXPECT_NE(other.Log().find(R"("session":"lb-robot-0-0")"), std::string::npos) << other.Log();
}

}  // namespace
}  // namespace sparseplan::client
