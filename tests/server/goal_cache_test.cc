// Rank/Plan session_id: the server reuses a session's cached goal encoding. On the real server: a hit
// answers exactly like a fresh encode, a changed goal under the same id is re-encoded, models and
// versions never share entries, entries expire with the session idle timeout, the cache is bounded
// (LRU) and an unloaded model's entries go with it; session ids are length-checked. In process: the
// GoalCache rules and its metrics.
#include "server/goal_cache.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "server/metrics.h"
#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

struct Ranked {
  grpc::Status status;
  std::vector<std::pair<int, float>> ranked;  // (index, cost), best first
};

Ranked Rank(v1::Planner::Stub& stub, v1::RankRequest request) {
  grpc::ClientContext context;
  SetTimeout(context, 30000);
  v1::RankResponse response;
  Ranked out;
  out.status = stub.Rank(&context, request, &response);
  for (const auto& r : response.ranked()) out.ranked.emplace_back(r.index(), r.cost());
  return out;
}

v1::RankRequest RankWith(const std::string& session_id, int goal_seed, const std::string& model = "",
                         const std::string& version = "") {
  v1::RankRequest r = MakeRankRequest(6, 2);
  r.set_session_id(session_id);
  *r.mutable_goal() = MakeGoal(goal_seed);
  r.mutable_model()->set_name(model);
  r.mutable_model()->set_version(version);
  return r;
}

// How the server obtained the goal of the last Rank of `session` (the request's log line):
// "hit", "miss" or "" when no line names the session.
class GoalLog {
 public:
  explicit GoalLog(const ServerProcess& server) : server_(server) {}
  // The goal_cache value of the line(s) added for `session` since the previous call for it.
  std::string Next(const std::string& session) {
    const auto hits = server_.LogLines(
        {"\"method\":\"Rank\"", "\"session\":\"" + session + "\"", "\"goal_cache\":\"hit\""});
    const auto misses = server_.LogLines(
        {"\"method\":\"Rank\"", "\"session\":\"" + session + "\"", "\"goal_cache\":\"miss\""});
    auto& [seen_hits, seen_misses] = seen_[session];
    std::string out;
    if (hits.size() > seen_hits) out += "hit";
    if (misses.size() > seen_misses) out += "miss";
    seen_hits = hits.size();
    seen_misses = misses.size();
    return out;
  }

 private:
  const ServerProcess& server_;
  std::map<std::string, std::pair<size_t, size_t>> seen_;
};

class GoalCacheServerTest : public ::testing::Test {
 protected:
  void StartServer(std::vector<std::string> args) {
    auto server = ServerProcess::Start({.args = args, .calibrate = true});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    channel_ = Connect(server_->address());
    planner_ = v1::Planner::NewStub(channel_);
    models_ = v1::Models::NewStub(channel_);
    log_ = std::make_unique<GoalLog>(*server_);
  }
  void TearDown() override {
    planner_.reset();
    models_.reset();
    channel_.reset();
    if (server_) {
      EXPECT_EQ(server_->Stop(), 0);
    }
  }
  // A Rank that must succeed; returns its ranking and checks how the goal was obtained.
  std::vector<std::pair<int, float>> RankOk(const v1::RankRequest& request, const std::string& expect_goal) {
    Ranked r = Rank(*planner_, request);
    EXPECT_TRUE(r.status.ok()) << r.status.error_message();
    if (!request.session_id().empty()) {
      EXPECT_EQ(log_->Next(request.session_id()), expect_goal) << "session " << request.session_id();
    }
    return r.ranked;
  }
  // Models.Load of one version (the admin call a hot reload makes).
  grpc::Status LoadVersion(const std::string& name, const std::string& version) {
    grpc::ClientContext context;
    SetTimeout(context, 60000);
    v1::LoadModelRequest load;
    load.set_name(name);
    load.set_version(version);
    v1::ModelDescription d;
    return models_->Load(&context, load, &d);
  }

  std::unique_ptr<ServerProcess> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Planner::Stub> planner_;
  std::unique_ptr<v1::Models::Stub> models_;
  std::unique_ptr<GoalLog> log_;
};

TEST_F(GoalCacheServerTest, HitAnswersLikeAFreshEncode) {
  StartServer({"--threads", "2"});
  const auto fresh = RankOk(RankWith("", 99), "");
  ASSERT_FALSE(fresh.empty());
  EXPECT_EQ(RankOk(RankWith("robot-a", 99), "miss"), fresh);
  EXPECT_EQ(RankOk(RankWith("robot-a", 99), "hit"), fresh);
  EXPECT_EQ(RankOk(RankWith("robot-a", 99), "hit"), fresh);
  // Plan takes the same path.
  v1::PlanRequest plan = MakePlanRequest();
  plan.set_session_id("robot-p");
  for (const char* expect : {"miss", "hit"}) {
    grpc::ClientContext context;
    SetTimeout(context, 30000);
    v1::PlanResponse response;
    ASSERT_TRUE(planner_->Plan(&context, plan, &response).ok());
    const auto lines = server_->LogLines(
        {"\"method\":\"Plan\"", "\"session\":\"robot-p\"", std::string("\"goal_cache\":\"") + expect + "\""});
    EXPECT_EQ(lines.size(), 1u) << expect;
  }
  // No session id: nothing about the cache in the line.
  EXPECT_TRUE(server_->LogLines({"\"method\":\"Rank\"", "goal_cache", "\"code\":\"OK\""}).size() == 3);
}

TEST_F(GoalCacheServerTest, ChangedGoalUnderTheSameSessionIsReencoded) {
  StartServer({"--threads", "2"});
  const auto fresh_a = RankOk(RankWith("", 99), "");
  const auto fresh_b = RankOk(RankWith("", 42), "");
  ASSERT_NE(fresh_a, fresh_b);  // the goals differ enough to tell apart
  EXPECT_EQ(RankOk(RankWith("robot-a", 99), "miss"), fresh_a);
  EXPECT_EQ(RankOk(RankWith("robot-a", 42), "miss"), fresh_b);
  EXPECT_EQ(RankOk(RankWith("robot-a", 42), "hit"), fresh_b);
  // A goal differing only in its proprio is a different goal too.
  v1::RankRequest proprio = RankWith("robot-a", 42);
  proprio.mutable_goal()->set_proprio(0, proprio.goal().proprio(0) + 0.5f);
  v1::RankRequest proprio_fresh = proprio;
  proprio_fresh.clear_session_id();
  const auto fresh_p = RankOk(proprio_fresh, "");
  EXPECT_EQ(RankOk(proprio, "miss"), fresh_p);
  // The same pixels sent as raw RGB instead of PNG: a different encoding, re-encoded (same answer).
  v1::RankRequest raw = RankWith("robot-a", 42);
  *raw.mutable_goal()->mutable_image() = RawImage(42);
  v1::RankRequest raw_fresh = raw;
  raw_fresh.clear_session_id();
  EXPECT_EQ(RankOk(raw, "miss"), RankOk(raw_fresh, ""));
  EXPECT_EQ(RankOk(raw, "hit"), RankOk(raw_fresh, ""));
}

TEST_F(GoalCacheServerTest, ModelsAndVersionsDoNotShare) {
  TempDir repo;
  ASSERT_TRUE(
      io::WriteModelBundle(*io::MakeRandomModelBundle(io::SmallConfig(), 1), repo.File("arm/1")).ok());
  ASSERT_TRUE(
      io::WriteModelBundle(*io::MakeRandomModelBundle(io::SmallConfig(), 2), repo.File("arm/2")).ok());
  ASSERT_TRUE(
      io::WriteModelBundle(*io::MakeRandomModelBundle(io::SmallConfig(), 3), repo.File("leg/1")).ok());
  StartServer({"--threads", "2", "--no-calibrate", "--model-repository", repo.path()});
  // Load every version of arm (the repository serves the latest at start).
  ASSERT_TRUE(LoadVersion("arm", "1").ok());
  const auto arm1 = RankOk(RankWith("", 99, "arm", "1"), "");
  const auto arm2 = RankOk(RankWith("", 99, "arm", "2"), "");
  const auto leg1 = RankOk(RankWith("", 99, "leg", "1"), "");
  ASSERT_NE(arm1, arm2);
  ASSERT_NE(arm1, leg1);
  EXPECT_EQ(RankOk(RankWith("robot-a", 99, "arm", "1"), "miss"), arm1);
  EXPECT_EQ(RankOk(RankWith("robot-a", 99, "arm", "2"), "miss"), arm2);
  EXPECT_EQ(RankOk(RankWith("robot-a", 99, "leg", "1"), "miss"), leg1);
  // Each (session, model, version) keeps its own entry.
  EXPECT_EQ(RankOk(RankWith("robot-a", 99, "arm", "1"), "hit"), arm1);
  EXPECT_EQ(RankOk(RankWith("robot-a", 99, "arm", "2"), "hit"), arm2);
  EXPECT_EQ(RankOk(RankWith("robot-a", 99, "leg", "1"), "hit"), leg1);

  // Unloading a version drops its entries; loading it again starts over.
  {
    grpc::ClientContext context;
    SetTimeout(context, 10000);
    v1::UnloadModelRequest unload;
    unload.mutable_model()->set_name("arm");
    unload.mutable_model()->set_version("1");
    v1::UnloadModelResponse r;
    ASSERT_TRUE(models_->Unload(&context, unload, &r).ok());
  }
  EXPECT_EQ(Rank(*planner_, RankWith("robot-a", 99, "arm", "1")).status.error_code(),
            grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(log_->Next("robot-a"), "");  // refused before the goal
  ASSERT_TRUE(LoadVersion("arm", "1").ok());
  EXPECT_EQ(RankOk(RankWith("robot-a", 99, "arm", "1"), "miss"), arm1);
  EXPECT_EQ(RankOk(RankWith("robot-a", 99, "arm", "2"), "hit"), arm2);
}

TEST_F(GoalCacheServerTest, BoundedLeastRecentlyUsed) {
  StartServer({"--threads", "2", "--goal-cache-entries", "2"});
  const auto fresh = RankOk(RankWith("", 99), "");
  EXPECT_EQ(RankOk(RankWith("a", 99), "miss"), fresh);
  EXPECT_EQ(RankOk(RankWith("b", 99), "miss"), fresh);
  EXPECT_EQ(RankOk(RankWith("a", 99), "hit"), fresh);   // a is now the most recent
  EXPECT_EQ(RankOk(RankWith("c", 99), "miss"), fresh);  // evicts b
  EXPECT_EQ(RankOk(RankWith("a", 99), "hit"), fresh);
  EXPECT_EQ(RankOk(RankWith("c", 99), "hit"), fresh);
  EXPECT_EQ(RankOk(RankWith("b", 99), "miss"), fresh);  // evicts a
  EXPECT_EQ(RankOk(RankWith("a", 99), "miss"), fresh);
}

TEST_F(GoalCacheServerTest, OffWithZeroEntries) {
  StartServer({"--threads", "2", "--goal-cache-entries", "0"});
  const auto fresh = RankOk(RankWith("", 99), "");
  EXPECT_EQ(RankOk(RankWith("a", 99), ""), fresh);
  EXPECT_EQ(RankOk(RankWith("a", 99), ""), fresh);
}

TEST_F(GoalCacheServerTest, EntriesExpireWithTheSessionIdleTimeout) {
  StartServer({"--threads", "2", "--session-idle-timeout-s", "1"});
  const auto fresh = RankOk(RankWith("", 99), "");
  EXPECT_EQ(RankOk(RankWith("a", 99), "miss"), fresh);
  EXPECT_EQ(RankOk(RankWith("a", 99), "hit"), fresh);
  std::this_thread::sleep_for(std::chrono::milliseconds(1600));
  EXPECT_EQ(RankOk(RankWith("a", 99), "miss"), fresh);
  EXPECT_EQ(RankOk(RankWith("a", 99), "hit"), fresh);
}

TEST_F(GoalCacheServerTest, SessionIdLengthIsChecked) {
  StartServer({"--threads", "2", "--quiet"});
  Ranked ok = Rank(*planner_, RankWith(std::string(128, 's'), 99));
  EXPECT_TRUE(ok.status.ok()) << ok.status.error_message();
  Ranked bad = Rank(*planner_, RankWith(std::string(129, 's'), 99));
  EXPECT_EQ(bad.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(bad.status.error_message().find("session_id"), std::string::npos) << bad.status.error_message();
  v1::PlanRequest plan = MakePlanRequest();
  plan.set_session_id(std::string(129, 's'));
  grpc::ClientContext context;
  SetTimeout(context, 30000);
  v1::PlanResponse response;
  grpc::Status st = planner_->Plan(&context, plan, &response);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("session_id"), std::string::npos) << st.error_message();
}

// In process: the cache's own rules.
using server::DigestGoal;
using server::EncodedGoal;
using server::GoalCache;
using server::GoalCacheOptions;
using server::HostedModel;

std::shared_ptr<const HostedModel> Hosted(const std::string& name, const std::string& version) {
  auto h = std::make_shared<HostedModel>();
  h->name = name;
  h->version = version;
  return h;
}

std::shared_ptr<const EncodedGoal> Goal(float v) {
  auto g = std::make_shared<EncodedGoal>();
  g->visual = {v};
  return g;
}

TEST(GoalCacheTest, DigestCoversImageAndProprio) {
  const v1::Goal a = MakeGoal(1);
  EXPECT_EQ(DigestGoal(a), DigestGoal(MakeGoal(1)));
  EXPECT_NE(DigestGoal(a), DigestGoal(MakeGoal(2)));
  v1::Goal p = a;
  p.set_proprio(0, p.proprio(0) + 1e-6f);
  EXPECT_NE(DigestGoal(a), DigestGoal(p));
  v1::Goal raw;
  *raw.mutable_image() = RawImage(1);
  v1::Goal wide = raw;
  wide.mutable_image()->mutable_raw()->set_width(kImageSize * 2);
  wide.mutable_image()->mutable_raw()->set_height(kImageSize / 2);
  EXPECT_NE(DigestGoal(raw), DigestGoal(wide));  // same bytes, another size
  v1::Goal encoded;
  encoded.mutable_image()->set_encoded(raw.image().raw().data());
  EXPECT_NE(DigestGoal(raw), DigestGoal(encoded));  // same bytes, another encoding
}

TEST(GoalCacheTest, MatchesDigestAndModelObject) {
  GoalCache cache(GoalCacheOptions{});
  const absl::Time t0 = absl::Now();
  auto arm = Hosted("arm", "1");
  const auto d1 = DigestGoal(MakeGoal(1)), d2 = DigestGoal(MakeGoal(2));
  EXPECT_EQ(cache.Find("s", arm, d1, t0), nullptr);
  cache.Put("s", arm, d1, Goal(1), t0);
  ASSERT_NE(cache.Find("s", arm, d1, t0), nullptr);
  EXPECT_EQ(cache.Find("s", arm, d1, t0)->visual[0], 1);
  EXPECT_EQ(cache.Find("s", arm, d2, t0), nullptr);                 // another goal
  EXPECT_EQ(cache.Find("t", arm, d1, t0), nullptr);                 // another session
  EXPECT_EQ(cache.Find("s", Hosted("arm", "2"), d1, t0), nullptr);  // another version
  EXPECT_EQ(cache.Find("s", Hosted("arm", "1"), d1, t0), nullptr);  // a reload of the same version
  cache.Put("s", arm, d2, Goal(2), t0);                             // replaces
  EXPECT_EQ(cache.Find("s", arm, d1, t0), nullptr);
  EXPECT_EQ(cache.Find("s", arm, d2, t0)->visual[0], 2);
  const GoalCache::Counters c = cache.counters();
  EXPECT_EQ(c.hits, 3);
  EXPECT_EQ(c.misses, 6);
  EXPECT_EQ(c.entries, 1);
}

TEST(GoalCacheTest, ExpiresBoundsAndDropsModels) {
  GoalCacheOptions options;
  options.max_entries = 3;
  options.idle_timeout = absl::Seconds(10);
  GoalCache cache(options);
  const absl::Time t0 = absl::Now();
  auto arm1 = Hosted("arm", "1"), arm2 = Hosted("arm", "2"), leg = Hosted("leg", "1");
  const auto d = DigestGoal(MakeGoal(1));
  cache.Put("a", arm1, d, Goal(1), t0);
  cache.Put("a", arm2, d, Goal(2), t0 + absl::Seconds(1));
  cache.Put("a", leg, d, Goal(3), t0 + absl::Seconds(2));
  cache.Put("b", arm1, d, Goal(4), t0 + absl::Seconds(3));  // evicts (a, arm, 1)
  EXPECT_EQ(cache.counters().entries, 3);
  EXPECT_EQ(cache.counters().evictions, 1);
  EXPECT_EQ(cache.Find("a", arm1, d, t0 + absl::Seconds(3)), nullptr);
  // Expiry: (a, arm, 2) was last used at t0 + 1.
  EXPECT_EQ(cache.SweepIdle(t0 + absl::Seconds(11.5)), 1);
  EXPECT_EQ(cache.counters().entries, 2);
  EXPECT_EQ(cache.Find("a", leg, d, t0 + absl::Seconds(12.5)), nullptr);  // expired at lookup too
  EXPECT_NE(cache.Find("b", arm1, d, t0 + absl::Seconds(12.5)), nullptr);
  // Dropping a model takes its entries, only those.
  cache.Put("c", leg, d, Goal(5), t0 + absl::Seconds(13));
  cache.DropModel("arm", "");
  EXPECT_EQ(cache.Find("b", arm1, d, t0 + absl::Seconds(13)), nullptr);
  EXPECT_NE(cache.Find("c", leg, d, t0 + absl::Seconds(13)), nullptr);
  cache.DropModel("leg", "1");
  EXPECT_EQ(cache.counters().entries, 0);
}

TEST(GoalCacheTest, OffWithZeroEntries) {
  GoalCacheOptions options;
  options.max_entries = 0;
  GoalCache cache(options);
  auto arm = Hosted("arm", "1");
  const auto d = DigestGoal(MakeGoal(1));
  cache.Put("a", arm, d, Goal(1), absl::Now());
  EXPECT_EQ(cache.Find("a", arm, d, absl::Now()), nullptr);
  EXPECT_EQ(cache.counters().entries, 0);
}

TEST(GoalCacheTest, MetricsCountHitsAndMisses) {
  server::ServerMetrics metrics;
  GoalCache::Counters c;
  c.hits = 5;
  c.misses = 2;
  c.entries = 3;
  metrics.SampleGoalCache(c);
  c.hits = 7;
  metrics.SampleGoalCache(c);
  const std::string text = metrics.Text();
  EXPECT_NE(text.find("sparseplan_goal_cache_hits_total 7"), std::string::npos) << text;
  EXPECT_NE(text.find("sparseplan_goal_cache_misses_total 2"), std::string::npos) << text;
  EXPECT_NE(text.find("sparseplan_goal_cache_entries 3"), std::string::npos) << text;
}

}  // namespace
}  // namespace sparseplan::testing
