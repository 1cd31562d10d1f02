// The web view's per-session state and JSON in process (server/web_view_state.h, server/web_view.h): a
// ranked and a CEM observation as the view keeps them, the bounded latency window, the JSON of a session
// (frame PNG, tokens, costs, percentiles) and of the list, an unknown id.
#include <memory>
#include <string>

#include "absl/strings/escaping.h"
#include "core/ops/compute_pool.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "server/session_store.h"
#include "server/web_view.h"
#include "server/web_view_state.h"

namespace sparseplan::server {
namespace {

using nlohmann::json;

io::ModelConfig Config64() {
  io::ModelConfig c;
  c.encoder.image_size = 64;
  c.encoder.patch_size = 8;  // 8 x 8 patches
  return c;
}

v1::ActionChunkReply Reply(int64_t t, double total_ms) {
  v1::ActionChunkReply reply;
  reply.set_observation_timestep(t);
  reply.set_observed_cost(0.25f);
  reply.mutable_imagination()->set_drop_ratio(0.75f);
  reply.mutable_imagination()->set_chosen_by_budget(true);
  reply.mutable_timings()->set_queue_ms(1);
  reply.mutable_timings()->set_total_ms(total_ms);
  return reply;
}

Imagined Ranking() {
  Imagined im;
  im.costs = {3.0f, 1.0f, 2.0f};
  im.order = {1, 2, 0};
  im.subset.num_patches = 64;
  im.subset.indices = {0, 9, 63};
  return im;
}

DecodedImage Frame() {
  DecodedImage frame;
  frame.size = 64;
  frame.pixels.assign(64 * 64 * 3, 200);
  return frame;
}

TEST(SessionViewStateTest, KeepsTheLatestObservationAndABoundedLatencyWindow) {
  const io::ModelConfig c = Config64();
  ObservationView v = ViewOfReply(Ranking(), c, Reply(10, 5), Frame());
  EXPECT_TRUE(v.ranked);
  EXPECT_EQ(v.costs, std::vector<float>({3.0f, 1.0f, 2.0f}));  // the robot's order
  EXPECT_EQ(v.best_index, 1);
  EXPECT_EQ(v.grid, 8);
  EXPECT_EQ(v.num_patches, 64);
  EXPECT_EQ(v.kept_tokens, std::vector<int32_t>({0, 9, 63}));
  EXPECT_FLOAT_EQ(v.drop_ratio, 0.75f);
  EXPECT_TRUE(v.chosen_by_budget);
  EXPECT_EQ(v.frame.pixels.size(), 64u * 64 * 3);

  Imagined cem;
  cem.best_costs = {4.0f, 3.5f};
  cem.last_costs = {3.9f, 3.5f, 4.2f};  // the last iteration's samples, in sample order
  cem.cem_iterations = 2;
  cem.subset.num_patches = 64;
  cem.subset.indices = {5};
  v = ViewOfReply(cem, c, Reply(15, 6), DecodedImage{});
  EXPECT_FALSE(v.ranked);
  EXPECT_EQ(v.costs, std::vector<float>({3.5f, 3.9f, 4.2f}));  // the last iteration's, lowest first
  EXPECT_EQ(v.iteration_best, std::vector<float>({4.0f, 3.5f}));
  EXPECT_EQ(v.best_index, -1);
  EXPECT_EQ(v.cem_iterations, 2);

  SessionViewState state;
  for (int i = 0; i < SessionViewState::kMaxLatencies + 10; ++i) {
    state.Note(ViewOfReply(Ranking(), c, Reply(i, i), DecodedImage{}));
  }
  EXPECT_EQ(state.observations, SessionViewState::kMaxLatencies + 10);
  ASSERT_EQ(state.latencies_ms.size(), static_cast<size_t>(SessionViewState::kMaxLatencies));
  EXPECT_EQ(state.latencies_ms.front(), 10);  // the oldest kept
  EXPECT_EQ(state.latencies_ms.back(), SessionViewState::kMaxLatencies + 9);
  EXPECT_EQ(state.latest.timestep, SessionViewState::kMaxLatencies + 9);
}

class WebViewJsonTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto hosted = std::make_shared<HostedModel>();
    hosted->name = "maze";
    hosted->version = "3";
    session_ = std::make_shared<Session>();
    session_->id = "robot-\xff-1";  // client bytes, not UTF-8
    session_->model = hosted;
    session_->chunk_size = 10;
    {
      absl::MutexLock lock(&session_->mu);
      session_->last_used = absl::Now();
    }
    ASSERT_TRUE(store_.Add(session_).ok());
  }

  SessionStore store_{SessionStoreOptions{}};
  std::shared_ptr<Session> session_;
};

TEST_F(WebViewJsonTest, SessionBeforeAndAfterItsFirstAnsweredObservation) {
  auto body = ViewSessionJson(store_, session_->id);
  ASSERT_TRUE(body.ok()) << body.status();
  json j = json::parse(*body);
  EXPECT_EQ(j["id"], "robot-\xef\xbf\xbd-1");  // invalid UTF-8 replaced
  EXPECT_EQ(j["model"], "maze");
  EXPECT_EQ(j["version"], "3");
  EXPECT_EQ(j["observations"], 0);
  EXPECT_TRUE(j["latest"].is_null());
  EXPECT_TRUE(j["dropRatio"].is_null());
  EXPECT_EQ(j["latencyMs"]["count"], 0);

  {
    absl::MutexLock lock(&session_->mu);
    for (double ms : {10.0, 20.0, 30.0, 40.0}) {
      session_->view.Note(ViewOfReply(Ranking(), Config64(), Reply(5, ms), Frame()));
    }
  }
  body = ViewSessionJson(store_, session_->id);
  ASSERT_TRUE(body.ok()) << body.status();
  j = json::parse(*body);
  EXPECT_EQ(j["observations"], 4);
  EXPECT_EQ(j["chunkSize"], 10);
  // Nearest-rank percentiles of 10, 20, 30, 40.
  EXPECT_EQ(j["latencyMs"], json::parse(R"({"count": 4, "p50": 20.0, "p90": 40.0, "p99": 40.0,
                                            "recent": [10.0, 20.0, 30.0, 40.0]})"));
  const json& latest = j["latest"];
  EXPECT_EQ(latest["timestep"], 5);
  EXPECT_EQ(latest["tokens"],
            json::parse(R"({"grid": 8, "total": 64, "kept": [0, 9, 63], "singleToken": false})"));
  EXPECT_EQ(latest["plan"]["kind"], "ranking");
  EXPECT_EQ(latest["plan"]["bestIndex"], 1);
  EXPECT_EQ(latest["plan"]["costs"].size(), 3u);
  EXPECT_NEAR(latest["dropRatio"].get<double>(), 0.75, 1e-6);
  EXPECT_TRUE(latest["chosenByBudget"].get<bool>());
  EXPECT_NEAR(latest["timingsMs"]["total"].get<double>(), 40.0, 1e-9);
  EXPECT_EQ(latest["frame"]["width"], 64);
  std::string png;
  ASSERT_TRUE(absl::Base64Unescape(latest["frame"]["png"].get<std::string>(), &png));
  EXPECT_EQ(png.substr(0, 8), "\x89PNG\r\n\x1a\n");
}

TEST_F(WebViewJsonTest, UnknownSessionIsNotFoundNamingIt) {
  const auto body = ViewSessionJson(store_, "ghost");
  EXPECT_EQ(body.status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(body.status().message().substr(0, 40), "session_id: no session 'ghost' on this s");
}

TEST_F(WebViewJsonTest, ListIsMostRecentlyUsedFirst) {
  auto older = std::make_shared<Session>();
  older->id = "older";
  older->model = session_->model;
  {
    absl::MutexLock lock(&older->mu);
    older->last_used = absl::Now() - absl::Minutes(1);
  }
  ASSERT_TRUE(store_.Add(older).ok());
  ComputePool pool(1);
  ModelRepositoryOptions options;
  options.calibrate = false;
  auto models = ModelRepository::Create(options, pool);
  ASSERT_TRUE(models.ok()) << models.status();
  const json j = json::parse(ViewSessionsJson(store_, **models));
  EXPECT_EQ(j["sessionsHeld"], 2);
  ASSERT_EQ(j["sessions"].size(), 2u);
  EXPECT_EQ(j["sessions"][0]["model"], "maze");
  EXPECT_EQ(j["sessions"][1]["id"], "older");
  ASSERT_EQ(j["models"].size(), 1u);
  EXPECT_EQ(j["models"][0]["name"], "default");
}

}  // namespace
}  // namespace sparseplan::server
