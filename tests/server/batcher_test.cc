// Batcher admission, expiry, chunking and fairness in process, on a tiny random model: a full queue
// refuses new requests with a retry hint but never a continuation of an admitted one; jobs whose
// deadline passed or whose caller cancelled complete without reaching the engine, and an expired
// deadline is reported as such even when the transport also calls it cancelled; long jobs run as
// chunks with the costs of one call, stop within a chunk when cancelled, and let a light client in
// after at most one chunk.
#include "server/batcher.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <vector>

#include "absl/synchronization/notification.h"
#include "core/imagine/token_subset.h"
#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "server/cost_model.h"
#include "server/status_mapping.h"

namespace sparseplan::server {
namespace {

io::ModelConfig TinyConfig() {
  io::ModelConfig c = io::SmallConfig();
  c.encoder.image_size = 16;
  c.encoder.patch_size = 8;
  c.encoder.width = 16;
  c.encoder.depth = 1;
  c.encoder.heads = 2;
  c.encoder.mlp_width = 32;
  c.encoder.pos_embed_grid = 2;
  c.predictor.depth = 1;
  c.predictor.heads = 2;
  c.predictor.dim_head = 8;
  c.predictor.mlp_width = 32;
  return c;
}

// One valid rolling-out problem (K = 2, H = 1, one history frame of zeros) and its buffers.
struct Problem {
  explicit Problem(const WorldModel& model)
      : visual(static_cast<size_t>(model.num_patches()) * model.config().encoder.width, 0.0f),
        proprio(model.config().proprio.dim, 0.0f),
        candidates(2 * model.step_action_dim(), 0.0f),
        costs(2, -1.0f),
        subset(FullSubset(model.num_patches())) {}
  RolloutProblem Get() {
    RolloutContext ctx;
    ctx.history_frames = 1;
    ctx.history_visual = visual.data();
    ctx.history_proprio = proprio.data();
    ctx.goal_visual = visual.data();
    ctx.goal_proprio = proprio.data();
    ctx.subset = subset.indices;
    return RolloutProblem{ctx, 2, 1, candidates.data(), costs.data(), nullptr};
  }
  std::vector<float> visual, proprio, candidates, costs;
  TokenSubset subset;
};

class BatcherTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto model = WorldModel::Create(
        std::shared_ptr<const io::ModelBundle>(io::MakeRandomModelBundle(TinyConfig(), 3)));
    ASSERT_TRUE(model.ok()) << model.status();
    auto hosted = std::make_shared<HostedModel>();
    hosted->name = "tiny";
    hosted->version = "1";
    hosted->model = std::move(*model);
    hosted->cost = std::make_shared<CostModel>(hosted->model->config().predictor.num_hist, 1e-4, 1e-7, 1e-9);
    hosted_ = hosted;
  }

  // A job whose completion is recorded in *status.
  RolloutJob Job(Problem& p, absl::Status* status, bool continuation = false) {
    RolloutJob job;
    job.model = hosted_;
    job.problem = p.Get();
    job.client_id = "robot";
    job.continuation = continuation;
    job.done = [status](const absl::Status& st, const JobReport&) { *status = st; };
    return job;
  }

  ComputePool pool_{1};
  std::shared_ptr<const HostedModel> hosted_;
};

TEST_F(BatcherTest, FullQueueRefusesNewWorkButNotContinuations) {
  // A long batching window, a request that is still expected and more threads than queued candidates
  // keep everything queued until Shutdown runs it.
  ComputePool wide(8);
  Batcher batcher(BatcherOptions{true, 1 << 20, 60'000'000, 1}, wide);
  batcher.Expect();
  Problem a(*hosted_->model), b(*hosted_->model), c(*hosted_->model);
  absl::Status sa = absl::UnknownError("pending"), sb = sa, sc = sa;
  ASSERT_TRUE(batcher.Schedule(Job(a, &sa)).ok());
  const absl::Status refused = batcher.Schedule(Job(b, &sb));
  EXPECT_EQ(refused.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(refused.message().find("queue is full"), std::string::npos);
  const int64_t retry = RetryAfterMs(refused);
  EXPECT_GE(retry, 10);
  EXPECT_LE(retry, 10000);
  EXPECT_TRUE(batcher.Schedule(Job(c, &sc, /*continuation=*/true)).ok());
  EXPECT_EQ(batcher.queued_jobs(), 2);
  batcher.Shutdown();  // finishes the queued jobs
  batcher.Unexpect();
  EXPECT_TRUE(sa.ok()) << sa;
  EXPECT_TRUE(sc.ok()) << sc;
  EXPECT_EQ(sb.code(), absl::StatusCode::kUnknown);  // a refused job is never completed
  EXPECT_GE(a.costs[0], 0.0f);
  EXPECT_GE(c.costs[1], 0.0f);
  const Batcher::Counters counters = batcher.counters();
  EXPECT_EQ(counters.jobs_run, 2);
  EXPECT_EQ(counters.jobs_rejected, 1);
  EXPECT_EQ(batcher.Schedule(Job(b, &sb)).code(), absl::StatusCode::kUnavailable);
}

TEST_F(BatcherTest, BatchesWaitForCompanyOnlyWhileAJobIsExpected) {
  // 8 threads: a K = 2 job leaves threads without a candidate, so company is worth waiting for.
  ComputePool wide(8);
  Batcher batcher(BatcherOptions{true, 1 << 20, 60'000'000, 512}, wide);
  Problem a(*hosted_->model);
  absl::Notification done;
  RolloutJob job = Job(a, nullptr);
  job.done = [&](const absl::Status&, const JobReport&) { done.Notify(); };
  ASSERT_TRUE(batcher.Schedule(std::move(job)).ok());
  // Nothing is expected: the batch starts at once, not after the 60 s window.
  EXPECT_TRUE(done.WaitForNotificationWithTimeout(absl::Seconds(10)));

  // An expected job holds the batch until it arrives (or is given up); the late one joins.
  batcher.Expect();
  Problem b(*hosted_->model), c(*hosted_->model);
  absl::Notification b_done, c_done;
  int b_jobs = 0, c_jobs = 0;
  RolloutJob jb = Job(b, nullptr), jc = Job(c, nullptr);
  jb.client_id = "b";
  jc.client_id = "c";
  jb.done = [&](const absl::Status&, const JobReport& r) {
    b_jobs = r.batch_jobs;
    b_done.Notify();
  };
  jc.done = [&](const absl::Status&, const JobReport& r) {
    c_jobs = r.batch_jobs;
    c_done.Notify();
  };
  jc.fulfils_expectation = true;
  ASSERT_TRUE(batcher.Schedule(std::move(jb)).ok());
  EXPECT_FALSE(b_done.WaitForNotificationWithTimeout(absl::Milliseconds(200)));
  ASSERT_TRUE(batcher.Schedule(std::move(jc)).ok());
  EXPECT_TRUE(b_done.WaitForNotificationWithTimeout(absl::Seconds(10)));
  EXPECT_TRUE(c_done.WaitForNotificationWithTimeout(absl::Seconds(10)));
  EXPECT_EQ(b_jobs, 2);
  EXPECT_EQ(c_jobs, 2);
}

TEST_F(BatcherTest, BatchesDoNotWaitOnceEveryThreadHasACandidate) {
  // 2 threads and a K = 2 job: RunRollouts already gives each thread a candidate, so an expected job
  // does not hold the batch back for the 60 s window.
  ComputePool two(2);
  Batcher batcher(BatcherOptions{true, 1 << 20, 60'000'000, 512}, two);
  batcher.Expect();
  Problem a(*hosted_->model);
  absl::Notification done;
  int jobs = 0;
  RolloutJob job = Job(a, nullptr);
  job.done = [&](const absl::Status&, const JobReport& r) {
    jobs = r.batch_jobs;
    done.Notify();
  };
  ASSERT_TRUE(batcher.Schedule(std::move(job)).ok());
  EXPECT_TRUE(done.WaitForNotificationWithTimeout(absl::Seconds(10)));
  EXPECT_EQ(jobs, 1);
  batcher.Unexpect();
}

TEST_F(BatcherTest, BatchedJobsCostWhatEachCostsAlone) {
  // Distinct problems (different candidates), run as one batch (held together: 12 threads, 10 candidates,
  // the last job expected) whose candidates the engine runs side by side, and each alone on one thread.
  ComputePool many(12), one(1);
  std::vector<std::unique_ptr<Problem>> problems;
  for (int i = 0; i < 5; ++i) {
    problems.push_back(std::make_unique<Problem>(*hosted_->model));
    for (size_t k = 0; k < problems.back()->candidates.size(); ++k) {
      problems.back()->candidates[k] = 0.1f * static_cast<float>((i + 1) * (k % 3)) - 0.2f;
    }
  }
  auto run = [&](const std::vector<size_t>& which, ComputePool& pool) {
    Batcher batcher(BatcherOptions{true, 1 << 20, 60'000'000, 512}, pool);
    batcher.Expect();  // hold the batch until the last job is queued
    std::vector<absl::Status> status(which.size(), absl::UnknownError("pending"));
    std::vector<int> jobs(which.size(), 0);
    for (size_t n = 0; n < which.size(); ++n) {
      Problem& p = *problems[which[n]];
      for (float& c : p.costs) c = -1.0f;
      RolloutJob job = Job(p, &status[n]);
      job.client_id = "robot-" + std::to_string(which[n]);
      job.done = [&, n](const absl::Status& st, const JobReport& r) {
        status[n] = st;
        jobs[n] = r.batch_jobs;
      };
      if (n + 1 == which.size()) job.fulfils_expectation = true;
      EXPECT_TRUE(batcher.Schedule(std::move(job)).ok());
    }
    batcher.Shutdown();
    std::vector<float> costs;
    for (size_t n = 0; n < which.size(); ++n) {
      EXPECT_TRUE(status[n].ok()) << status[n];
      EXPECT_EQ(jobs[n], static_cast<int>(which.size()));
      costs.insert(costs.end(), problems[which[n]]->costs.begin(), problems[which[n]]->costs.end());
    }
    return costs;
  };
  const std::vector<float> batched = run({0, 1, 2, 3, 4}, many);
  std::vector<float> alone;
  for (size_t i = 0; i < problems.size(); ++i) {
    const std::vector<float> c = run({i}, one);
    alone.insert(alone.end(), c.begin(), c.end());
  }
  EXPECT_EQ(batched, alone);
  for (float c : batched) EXPECT_GE(c, 0.0f);
}

TEST_F(BatcherTest, ExpiredAndCancelledJobsNeverReachTheEngine) {
  Batcher batcher(BatcherOptions{true, 1 << 20, 60'000'000, 8}, pool_);
  Problem expired(*hosted_->model), cancelled(*hosted_->model), both(*hosted_->model), live(*hosted_->model);
  absl::Status s_expired, s_cancelled, s_both, s_live;
  RolloutJob j = Job(expired, &s_expired);
  j.deadline = absl::Now() - absl::Seconds(1);
  ASSERT_TRUE(batcher.Schedule(std::move(j)).ok());
  j = Job(cancelled, &s_cancelled);
  j.cancelled = [] { return true; };
  ASSERT_TRUE(batcher.Schedule(std::move(j)).ok());
  // gRPC marks a call whose deadline passed as cancelled as well: it is still a deadline.
  j = Job(both, &s_both);
  j.deadline = absl::Now() - absl::Seconds(1);
  j.cancelled = [] { return true; };
  ASSERT_TRUE(batcher.Schedule(std::move(j)).ok());
  ASSERT_TRUE(batcher.Schedule(Job(live, &s_live)).ok());
  batcher.Shutdown();
  EXPECT_EQ(s_expired.code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_EQ(s_cancelled.code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(s_both.code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_TRUE(s_live.ok());
  for (Problem* p : {&expired, &cancelled, &both}) EXPECT_EQ(p->costs[0], -1.0f);  // untouched
  EXPECT_GE(live.costs[0], 0.0f);
  const Batcher::Counters counters = batcher.counters();
  EXPECT_EQ(counters.jobs_expired, 2);
  EXPECT_EQ(counters.jobs_cancelled, 1);
  EXPECT_EQ(counters.jobs_run, 1);
  EXPECT_EQ(counters.engine_calls, 1);
}

// A problem of K candidates (H = 1) with distinct candidates, for the chunking tests.
struct WideProblem {
  WideProblem(const WorldModel& model, int K)
      : base(model), candidates(static_cast<size_t>(K) * model.step_action_dim()), costs(K, -1.0f), K(K) {
    for (size_t i = 0; i < candidates.size(); ++i) candidates[i] = 0.05f * static_cast<float>(i % 17) - 0.4f;
  }
  RolloutProblem Get() {
    RolloutProblem p = base.Get();
    p.num_candidates = K;
    p.candidates = candidates.data();
    p.costs = costs.data();
    return p;
  }
  Problem base;
  std::vector<float> candidates, costs;
  int K;
};

// A model whose cost model predicts `seconds_per_candidate` for each candidate of an H = 1 job.
std::shared_ptr<HostedModel> WithPredictedCost(const std::shared_ptr<const HostedModel>& hosted,
                                               double seconds_per_candidate) {
  auto copy = std::make_shared<HostedModel>(*hosted);
  const int P = hosted->model->num_patches();
  copy->cost = std::make_shared<CostModel>(hosted->model->config().predictor.num_hist, 0.0,
                                           seconds_per_candidate / P, 0.0);
  return copy;
}

TEST_F(BatcherTest, LongJobsRunAsChunksWithTheCostsOfOneCall) {
  // 0.1 s predicted per candidate and 0.25 s chunks: 16 candidates on 2 threads run as 8 chunks (the
  // fewest whose largest slice, ceil(16 / n) candidates, is predicted within 0.25 s; 7 would leave slices
  // of 3), each at least 2 candidates; costs equal those of one unsplit call.
  auto slow = WithPredictedCost(hosted_, 0.1);
  ComputePool two(2);
  auto run = [&](double chunk_seconds, int* chunks) {
    BatcherOptions options{true, 1 << 20, 0, 512};
    options.max_chunk_seconds = chunk_seconds;
    Batcher batcher(options, two);
    WideProblem p(*hosted_->model, 16);
    RolloutJob job;
    job.model = slow;
    job.problem = p.Get();
    job.client_id = "robot";
    absl::Status status = absl::UnknownError("pending");
    job.done = [&](const absl::Status& st, const JobReport& r) {
      status = st;
      *chunks = r.chunks;
    };
    EXPECT_TRUE(batcher.Schedule(std::move(job)).ok());
    batcher.Shutdown();
    EXPECT_TRUE(status.ok()) << status;
    EXPECT_EQ(batcher.counters().jobs_run, 1);
    EXPECT_EQ(batcher.counters().engine_calls, *chunks);
    return p.costs;
  };
  int chunked = 0, whole = 0;
  const std::vector<float> a = run(0.25, &chunked), b = run(0.0, &whole);
  EXPECT_EQ(chunked, 8);
  EXPECT_EQ(whole, 1);
  EXPECT_EQ(a, b);
  for (float c : a) EXPECT_GE(c, 0.0f);
}

TEST_F(BatcherTest, ACancelledJobStopsWithinOneChunkAndDropsTheRest) {
  auto slow = WithPredictedCost(hosted_, 1.0);
  BatcherOptions options{true, 1 << 20, 0, 512};
  options.max_chunk_seconds = 1.0;  // one candidate per chunk on one thread: 8 chunks
  Batcher batcher(options, pool_);
  WideProblem p(*hosted_->model, 8);
  RolloutJob job;
  job.model = slow;
  job.problem = p.Get();
  job.client_id = "robot";
  int polls = 0;
  job.cancelled = [&polls] { return ++polls > 3; };  // the caller goes away during the 4th chunk's check
  absl::Status status = absl::UnknownError("pending");
  int chunks_run = -1;
  job.done = [&](const absl::Status& st, const JobReport& r) {
    status = st;
    chunks_run = r.chunks;
  };
  ASSERT_TRUE(batcher.Schedule(std::move(job)).ok());
  batcher.Shutdown();
  EXPECT_EQ(status.code(), absl::StatusCode::kCancelled);
  EXPECT_NE(status.message().find("during imagination"), std::string::npos) << status;
  EXPECT_EQ(chunks_run, 3);
  for (int k = 0; k < 8; ++k) EXPECT_EQ(p.costs[k] >= 0.0f, k < 3) << k;  // later candidates never ran
  const Batcher::Counters c = batcher.counters();
  EXPECT_EQ(c.chunks_run, 3);
  EXPECT_EQ(c.chunks_dropped, 4);  // the 4th was taken and refused, 4 more were still queued
  EXPECT_EQ(c.jobs_cancelled, 1);
  EXPECT_EQ(c.jobs_run, 0);
  EXPECT_EQ(batcher.queued_jobs(), 0);
  EXPECT_NEAR(batcher.queued_seconds(), 0.0, 1e-9);
}

TEST_F(BatcherTest, ALightClientWaitsAtMostOneChunkOfAHeavyOne) {
  // The engine thread is held by a first job (its cancellation check blocks) while a heavy client
  // queues 8 chunks and then a light client one small job. Served by arrival, the light job would run
  // after all 8; with fair queueing it runs after (or with) the heavy client's first chunk.
  auto slow = WithPredictedCost(hosted_, 1.0);
  BatcherOptions options{true, 1 << 20, 0, 512};
  options.max_chunk_seconds = 1.0;
  Batcher batcher(options, pool_);
  absl::Notification gate;
  Problem blocker_problem(*hosted_->model);
  RolloutJob blocker = Job(blocker_problem, nullptr);
  blocker.client_id = "first";
  absl::Notification blocker_polled;
  blocker.cancelled = [&] {
    blocker_polled.Notify();
    gate.WaitForNotification();
    return false;
  };
  blocker.done = [](const absl::Status&, const JobReport&) {};
  ASSERT_TRUE(batcher.Schedule(std::move(blocker)).ok());
  blocker_polled.WaitForNotification();

  WideProblem heavy_problem(*hosted_->model, 8);
  RolloutJob heavy;
  heavy.model = slow;
  heavy.problem = heavy_problem.Get();
  heavy.client_id = "heavy";
  int64_t chunks_before_heavy_done = -1, chunks_before_light_done = -1;
  heavy.done = [&](const absl::Status& st, const JobReport&) {
    EXPECT_TRUE(st.ok()) << st;
    chunks_before_heavy_done = batcher.counters().chunks_run;
  };
  ASSERT_TRUE(batcher.Schedule(std::move(heavy)).ok());
  Problem light_problem(*hosted_->model);
  RolloutJob light = Job(light_problem, nullptr);
  light.client_id = "light";
  light.done = [&](const absl::Status& st, const JobReport&) {
    EXPECT_TRUE(st.ok()) << st;
    chunks_before_light_done = batcher.counters().chunks_run;
  };
  ASSERT_TRUE(batcher.Schedule(std::move(light)).ok());
  gate.Notify();
  batcher.Shutdown();
  // The blocker, at most one heavy chunk, the light job.
  EXPECT_LE(chunks_before_light_done, 3);
  EXPECT_EQ(chunks_before_heavy_done, 10);
}

TEST(CostModelTest, CalibratesOnAClsTokenModel) {
  // One token per frame: nothing to drop, so calibration varies the batch; the fit must still predict
  // more time for more candidates and a positive per-row cost.
  io::ModelConfig c = TinyConfig();
  c.predictor.visual_tokens = io::VisualTokens::kCls;
  auto model = WorldModel::Create(std::shared_ptr<const io::ModelBundle>(io::MakeRandomModelBundle(c, 4)));
  ASSERT_TRUE(model.ok()) << model.status();
  ComputePool pool(2);
  const CostModel cost = CostModel::Calibrate(**model, pool);
  const double small = cost.RawPredictSeconds({8, 3, 1, 1}), large = cost.RawPredictSeconds({800, 3, 1, 1});
  EXPECT_GT(small, 0.0);
  EXPECT_GT(large, small);
  // A CLS-token job fits the batcher like any other (K = 2, H = 1, one frame of zeros, subset {0}).
  std::vector<float> visual(c.encoder.width, 0.0f), proprio(c.proprio.dim, 0.0f),
      candidates(2 * (*model)->step_action_dim(), 0.0f), costs(2, -1.0f);
  const std::vector<int32_t> subset = {0};
  RolloutContext ctx{1, visual.data(), proprio.data(), nullptr, visual.data(), proprio.data(), subset, -1};
  RolloutProblem problem{ctx, 2, 1, candidates.data(), costs.data(), nullptr};
  EXPECT_TRUE(ValidateRolloutProblem(**model, problem).ok());
  RolloutScratch scratch;
  RunRollouts(**model, std::span<const RolloutProblem>(&problem, 1), scratch, pool);
  EXPECT_GE(costs[0], 0.0f);
  EXPECT_EQ(costs[0], costs[1]);
}

}  // namespace
}  // namespace sparseplan::server
