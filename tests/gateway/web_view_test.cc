// The live web view against the real sparseplan-server (gateway on, an API key) with the real
// sparseplan-robot driving PointMaze against it: the JSON endpoints (the key, an unknown session, a
// session's latest frame, kept tokens, costs, drop ratio and latencies, updating as the robot goes) and
// the page in headless Chromium: its DOM shows the session and its figures, and a screenshot is written
// to the build tree (SPARSEPLAN_WEB_VIEW_ARTIFACTS/web_view.png). The Chromium checks skip only when no
// chromium binary is installed (Debian's `chromium` package; scripts/setup.sh installs it).
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/str_split.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "tests/gateway/api_requests.h"
#include "tests/gateway/http_client.h"
#include "tests/support/child_process.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

using nlohmann::json;

constexpr char kSessionPrefix[] = "webview";

std::vector<std::string> Key() { return {std::string("x-api-key: ") + kPlanningKey}; }

json Body(const HttpResponse& r) {
  json j = json::parse(r.body, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(j.is_discarded()) << "not JSON: " << r.body;
  return j;
}

// The chromium binary on PATH ($SPARSEPLAN_CHROMIUM overrides), or "" when there is none.
std::string FindChromium() {
  if (const char* given = std::getenv("SPARSEPLAN_CHROMIUM")) return given;
  const char* path = std::getenv("PATH");
  for (const absl::string_view dir : absl::StrSplit(path ? path : "/usr/bin", ':')) {
    for (const char* name : {"chromium", "chromium-browser"}) {
      const std::string candidate = std::string(dir) + "/" + name;
      if (access(candidate.c_str(), X_OK) == 0) return candidate;
    }
  }
  return "";
}

class WebViewTest : public ::testing::Test {
 protected:
  // One server and one robot for the suite: the robot runs a long episode at 20 Hz with small plans, so
  // its session stays open and keeps changing while the tests look at it.
  static void SetUpTestSuite() {
    auto server = ServerProcess::Start({.args = {"--api-key", kPlanningKey}, .http = true});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server).release();
    auto robot = ChildProcess::Start({.binary = RobotBinary(),
                                      .args = {"--target",
                                               server_->address(),
                                               "--env",
                                               "pointmaze",
                                               "--fps",
                                               "20",
                                               "--episodes",
                                               "1",
                                               "--steps",
                                               "100000",
                                               "--horizon",
                                               "2",
                                               "--samples",
                                               "12",
                                               "--topk",
                                               "3",
                                               "--iterations",
                                               "3",
                                               "--drop-ratio",
                                               "0.5",
                                               "--session-prefix",
                                               kSessionPrefix,
                                               "--api-key",
                                               kPlanningKey},
                                      .log_dir = server_->dir(),
                                      .name = "robot"});
    ASSERT_TRUE(robot.ok()) << robot.status();
    robot_ = std::move(*robot).release();
    // Until the robot's session has answered a few observations.
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(90);
    while (std::chrono::steady_clock::now() < until &&
           robot_->Wait(std::chrono::milliseconds(0)) == std::nullopt) {
      const HttpResponse r = Get(server_->http_url("/v1/view/sessions"), Key());
      const json j = json::parse(r.body, nullptr, false);
      if (r.status == 200 && !j.is_discarded()) {
        for (const json& s : j["sessions"]) {
          if (s["id"].get<std::string>().rfind(kSessionPrefix, 0) == 0 && s["observations"].get<int>() >= 3) {
            session_id_ = s["id"];
          }
        }
      }
      if (!session_id_.empty()) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    ASSERT_FALSE(session_id_.empty()) << "no robot session answered 3 observations\n"
                                      << robot_->Stderr() << "\n"
                                      << server_->Log();
  }
  static void TearDownTestSuite() {
    if (robot_ != nullptr) robot_->Terminate(std::chrono::seconds(5));
    delete robot_;
    robot_ = nullptr;
    if (server_ != nullptr) {
      // View calls are no API calls: no log line, and the key is never written.
      const std::string log = server_->Log();
      EXPECT_EQ(log.find("View"), std::string::npos) << log;
      EXPECT_EQ(log.find("/v1/view"), std::string::npos) << log;
      EXPECT_EQ(log.find(kPlanningKey), std::string::npos) << log;
    }
    delete server_;
    server_ = nullptr;
  }
  void SetUp() override {
    ASSERT_NE(server_, nullptr);
    ASSERT_FALSE(session_id_.empty());
  }

  static std::string Url(const std::string& path) { return server_->http_url(path); }
  static json Session() {
    const HttpResponse r = Get(Url("/v1/view/sessions/" + session_id_), Key());
    EXPECT_EQ(r.status, 200) << r.body;
    return Body(r);
  }
  // Runs chromium on the page with the key in the fragment; its virtual time lets the page poll a few
  // times before the DOM is dumped or the screenshot taken.
  static absl::StatusOr<RunResult> Chromium(const std::string& chromium, std::vector<std::string> args) {
    TempDir profile;
    std::vector<std::string> all = {"--headless=new",
                                    "--no-sandbox",
                                    "--disable-gpu",
                                    "--no-first-run",
                                    "--user-data-dir=" + profile.path(),
                                    "--virtual-time-budget=4000"};
    all.insert(all.end(), args.begin(), args.end());
    all.push_back(Url("/view#key=") + kPlanningKey);
    return RunToExit(chromium, all, std::chrono::seconds(90));
  }

  static ServerProcess* server_;
  static ChildProcess* robot_;
  static std::string session_id_;
};
ServerProcess* WebViewTest::server_ = nullptr;
ChildProcess* WebViewTest::robot_ = nullptr;
std::string WebViewTest::session_id_;

TEST_F(WebViewTest, JsonNeedsAPlanningKeyThePageDoesNot) {
  for (const std::vector<std::string>& headers :
       {std::vector<std::string>{}, std::vector<std::string>{"x-api-key: not-a-key"}}) {
    for (const std::string& path : {std::string("/v1/view/sessions"), "/v1/view/sessions/" + session_id_}) {
      const HttpResponse r = Get(Url(path), headers);
      EXPECT_EQ(r.status, 401) << path << " " << r.body;
      EXPECT_EQ(Body(r).value("code", -1), 16) << r.body;  // UNAUTHENTICATED
    }
  }
  EXPECT_EQ(Get(Url("/v1/view/sessions"), {std::string("Authorization: Bearer ") + kPlanningKey}).status,
            200);
  // The page holds no data; it is served to anyone, with a policy that keeps it to its own origin.
  const HttpResponse page = Get(Url("/view"));
  ASSERT_EQ(page.status, 200) << page.body;
  EXPECT_EQ(page.headers.at("content-type"), "text/html; charset=utf-8");
  EXPECT_NE(page.headers.at("content-security-policy").find("connect-src 'self'"), std::string::npos);
  EXPECT_EQ(page.headers.at("referrer-policy"), "no-referrer");
  EXPECT_NE(page.body.find("id=\"candidate-costs\""), std::string::npos);
  EXPECT_EQ(Post(Url("/view"), "{}").status, 405);
}

TEST_F(WebViewTest, UnknownSessionIs404NamingIt) {
  const HttpResponse r = Get(Url("/v1/view/sessions/no-such-robot"), Key());
  EXPECT_EQ(r.status, 404) << r.body;
  const json j = Body(r);
  EXPECT_EQ(j.value("code", -1), 5) << r.body;  // NOT_FOUND
  const std::string message = j.value("message", "");
  EXPECT_EQ(message.rfind("session_id: no session 'no-such-robot' on this server", 0), 0u) << message;
  EXPECT_EQ(j["details"], json::array()) << r.body;
  // Strict like the API: no query parameters.
  EXPECT_EQ(Get(Url("/v1/view/sessions?all=1"), Key()).status, 400);
}

TEST_F(WebViewTest, ListsModelsAndTheRobotsSession) {
  const HttpResponse r = Get(Url("/v1/view/sessions"), Key());
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.headers.at("cache-control"), "no-store");
  const json j = Body(r);
  ASSERT_EQ(j["models"].size(), 1u) << r.body;
  EXPECT_EQ(j["models"][0]["name"], "default");
  EXPECT_EQ(j["models"][0]["state"], "READY");
  EXPECT_EQ(j["models"][0]["numPatches"], 64);
  EXPECT_GE(j["sessionsHeld"].get<int>(), 1);
  bool listed = false;
  for (const json& s : j["sessions"]) {
    if (s["id"] != session_id_) continue;
    listed = true;
    EXPECT_EQ(s["model"], "default");
    EXPECT_GE(s["observations"].get<int>(), 3);
    EXPECT_NEAR(s["dropRatio"].get<double>(), 0.5, 1e-6);
    EXPECT_GT(s["latencyMs"]["p50"].get<double>(), 0.0);
  }
  EXPECT_TRUE(listed) << r.body;
}

TEST_F(WebViewTest, SessionShowsItsLatestFramePlanAndLatencies) {
  const json s = Session();
  EXPECT_EQ(s["id"], session_id_);
  EXPECT_EQ(s["model"], "default");
  EXPECT_EQ(s["selector"], "random");
  const json& latest = s["latest"];
  ASSERT_TRUE(latest.is_object()) << s.dump();
  EXPECT_GE(latest["timestep"].get<int64_t>(), 0);
  // The frame as the encoder saw it: a 64x64 PNG.
  ASSERT_TRUE(latest["frame"].is_object()) << s.dump();
  EXPECT_EQ(latest["frame"]["width"], 64);
  std::string png;
  ASSERT_TRUE(absl::Base64Unescape(latest["frame"]["png"].get<std::string>(), &png));
  ASSERT_GT(png.size(), 24u);
  EXPECT_EQ(png.substr(0, 8), "\x89PNG\r\n\x1a\n");
  // Kept tokens: half of the 8 x 8 patches at drop ratio 0.5, distinct and in the grid.
  const json& tokens = latest["tokens"];
  EXPECT_EQ(tokens["grid"], 8);
  EXPECT_EQ(tokens["total"], 64);
  EXPECT_FALSE(tokens["singleToken"].get<bool>());
  const std::vector<int> kept = tokens["kept"];
  ASSERT_EQ(kept.size(), 32u);
  for (size_t i = 0; i < kept.size(); ++i) {
    EXPECT_GE(kept[i], 0);
    EXPECT_LT(kept[i], 64);
    if (i > 0) {
      EXPECT_LT(kept[i - 1], kept[i]);
    }
  }
  EXPECT_NEAR(latest["dropRatio"].get<double>(), 0.5, 1e-6);
  // The robot asks for server CEM (12 samples): the costs are those of the last iteration's 12 candidates,
  // lowest first, the best of each iteration beside them; the lowest is that of the last iteration.
  const json& plan = latest["plan"];
  EXPECT_EQ(plan["kind"], "cem");
  EXPECT_EQ(plan["bestIndex"], -1);
  EXPECT_GE(plan["cemIterations"].get<int>(), 1);
  ASSERT_EQ(plan["costs"].size(), 12u) << plan.dump();
  for (const json& c : plan["costs"]) EXPECT_TRUE(std::isfinite(c.get<double>()));
  for (size_t i = 1; i < plan["costs"].size(); ++i) EXPECT_LE(plan["costs"][i - 1], plan["costs"][i]);
  ASSERT_EQ(plan["iterationBest"].size(), plan["cemIterations"].get<size_t>());
  EXPECT_FLOAT_EQ(plan["iterationBest"].back().get<float>(), plan["costs"][0].get<float>());
  EXPECT_GT(latest["timingsMs"]["total"].get<double>(), 0.0);
  // Latency percentiles over the recent observations.
  const json& latency = s["latencyMs"];
  EXPECT_GE(latency["count"].get<int>(), 3);
  EXPECT_EQ(latency["recent"].size(), latency["count"].get<size_t>());
  EXPECT_GT(latency["p50"].get<double>(), 0.0);
  EXPECT_LE(latency["p50"].get<double>(), latency["p90"].get<double>());
  EXPECT_LE(latency["p90"].get<double>(), latency["p99"].get<double>());
}

TEST_F(WebViewTest, SessionUpdatesAsTheRobotGoes) {
  const json before = Session();
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  json after = before;
  while (std::chrono::steady_clock::now() < until &&
         after["observations"].get<int64_t>() == before["observations"].get<int64_t>()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    after = Session();
  }
  EXPECT_GT(after["observations"].get<int64_t>(), before["observations"].get<int64_t>());
  EXPECT_GT(after["latest"]["timestep"].get<int64_t>(), before["latest"]["timestep"].get<int64_t>());
}

TEST_F(WebViewTest, PageInHeadlessChromiumShowsTheSession) {
  const std::string chromium = FindChromium();
  if (chromium.empty()) {
    // Fails rather than skips, as format_check does without clang-format-14: scripts/setup.sh installs
    // chromium, so its absence is a broken setup, not a reason to leave the page untested.
    FAIL() << "no chromium on PATH (scripts/setup.sh installs chromium fonts-dejavu-core; or set "
              "SPARSEPLAN_CHROMIUM): the page's browser checks need it";
  }
  auto dom = Chromium(chromium, {"--dump-dom"});
  ASSERT_TRUE(dom.ok()) << dom.status();
  ASSERT_EQ(dom->exit_code, 0) << dom->err;
  const std::string& html = dom->out;
  // The chosen session (the most recently used: the robot's), its figures and the frame's mask.
  EXPECT_NE(html.find("data-session=\"" + session_id_ + "\">" + session_id_ + "</span>"), std::string::npos)
      << html;
  EXPECT_NE(html.find("id=\"drop-ratio\">0.50</span>"), std::string::npos) << html;
  EXPECT_NE(html.find("class=\"cost-bar"), std::string::npos) << html;
  EXPECT_NE(html.find("class=\"kept\""), std::string::npos) << html;
  EXPECT_NE(html.find("class=\"dropped\""), std::string::npos) << html;
  EXPECT_NE(html.find("data:image/png;base64,"), std::string::npos) << html;
  EXPECT_EQ(html.find("id=\"latency-p50\">–"), std::string::npos) << html;
  EXPECT_NE(html.find("<td>default</td>"), std::string::npos) << html;  // the models table
  EXPECT_NE(html.find("live, updated"), std::string::npos) << html;
  // The key is kept in the tab, not shown: not in the DOM, gone from the address bar.
  EXPECT_EQ(html.find(kPlanningKey), std::string::npos) << html;

  const std::filesystem::path dir = SPARSEPLAN_WEB_VIEW_ARTIFACTS;
  std::filesystem::create_directories(dir);
  const std::string screenshot = (dir / "web_view.png").string();
  std::filesystem::remove(screenshot);
  auto shot = Chromium(chromium, {"--screenshot=" + screenshot, "--window-size=1280,900"});
  ASSERT_TRUE(shot.ok()) << shot.status();
  ASSERT_EQ(shot->exit_code, 0) << shot->err;
  const std::string png = ReadFile(screenshot);
  ASSERT_GT(png.size(), 10000u) << screenshot;
  EXPECT_EQ(png.substr(0, 8), "\x89PNG\r\n\x1a\n");
  // IHDR: width and height, big-endian, at bytes 16..23.
  auto be32 = [&png](size_t at) {
    return (static_cast<uint32_t>(static_cast<unsigned char>(png[at])) << 24) |
           (static_cast<uint32_t>(static_cast<unsigned char>(png[at + 1])) << 16) |
           (static_cast<uint32_t>(static_cast<unsigned char>(png[at + 2])) << 8) |
           static_cast<uint32_t>(static_cast<unsigned char>(png[at + 3]));
  };
  EXPECT_EQ(be32(16), 1280u);
  EXPECT_EQ(be32(20), 900u);
  std::cout << "web view screenshot: " << screenshot << "\n";
}

}  // namespace
}  // namespace sparseplan::testing
