// ComputePool: every index runs exactly once for any n and thread count, nested calls run inline on the
// calling thread, and concurrent callers are all served.
#include "core/ops/compute_pool.h"

#include <atomic>
#include <cstdint>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include "gtest/gtest.h"

namespace sparseplan {
namespace {

class ComputePoolCountTest : public testing::TestWithParam<std::tuple<int, int64_t>> {};

TEST_P(ComputePoolCountTest, RunsEveryIndexExactlyOnce) {
  const auto [threads, n] = GetParam();
  ComputePool pool(threads);
  EXPECT_EQ(pool.num_threads(), threads);
  std::vector<std::atomic<int>> hits(static_cast<size_t>(n));
  for (auto& h : hits) h.store(0);
  std::atomic<int64_t> calls{0};
  pool.ParallelFor(n, [&](int64_t i) {
    ASSERT_GE(i, 0);
    ASSERT_LT(i, n);
    hits[static_cast<size_t>(i)].fetch_add(1);
    calls.fetch_add(1);
  });
  EXPECT_EQ(calls.load(), n);
  for (int64_t i = 0; i < n; ++i) EXPECT_EQ(hits[static_cast<size_t>(i)].load(), 1) << "index " << i;
}

INSTANTIATE_TEST_SUITE_P(ThreadsAndSizes, ComputePoolCountTest,
                         testing::Combine(testing::Values(1, 3), testing::Values<int64_t>(0, 1, 7, 1000)));

TEST(ComputePoolTest, NegativeCountRunsNothing) {
  ComputePool pool(3);
  int calls = 0;
  pool.ParallelFor(-5, [&](int64_t) { ++calls; });
  EXPECT_EQ(calls, 0);
}

TEST(ComputePoolTest, RepeatedCallsOnOnePoolStayCorrect) {
  // Many back-to-back calls exercise the generation handshake between the caller and the workers.
  ComputePool pool(3);
  for (int round = 0; round < 200; ++round) {
    const int64_t n = 1 + round % 37;
    std::atomic<int64_t> sum{0};
    pool.ParallelFor(n, [&](int64_t i) { sum.fetch_add(i + 1); });
    ASSERT_EQ(sum.load(), n * (n + 1) / 2) << "round " << round;
  }
}

TEST(ComputePoolTest, NestedParallelForRunsInlineOnTheCallingThread) {
  ComputePool pool(3);
  constexpr int64_t kOuter = 12, kInner = 9;
  std::vector<std::atomic<int>> hits(kOuter * kInner);
  for (auto& h : hits) h.store(0);
  std::atomic<int> inner_on_other_thread{0};
  pool.ParallelFor(kOuter, [&](int64_t o) {
    const std::thread::id outer_thread = std::this_thread::get_id();
    pool.ParallelFor(kInner, [&](int64_t i) {
      if (std::this_thread::get_id() != outer_thread) inner_on_other_thread.fetch_add(1);
      hits[static_cast<size_t>(o * kInner + i)].fetch_add(1);
    });
  });
  EXPECT_EQ(inner_on_other_thread.load(), 0);
  for (size_t i = 0; i < hits.size(); ++i) EXPECT_EQ(hits[i].load(), 1) << "index " << i;
}

TEST(ComputePoolTest, ConcurrentCallersBothComplete) {
  ComputePool pool(3);
  constexpr int kRounds = 50;
  constexpr int64_t kN = 1000;
  std::atomic<int64_t> totals[2] = {0, 0};
  auto caller = [&](int id) {
    for (int r = 0; r < kRounds; ++r) {
      pool.ParallelFor(kN, [&](int64_t i) { totals[id].fetch_add(i); });
    }
  };
  std::thread a(caller, 0), b(caller, 1);
  a.join();
  b.join();
  const int64_t expected = kRounds * (kN * (kN - 1) / 2);
  EXPECT_EQ(totals[0].load(), expected);
  EXPECT_EQ(totals[1].load(), expected);
}

TEST(ComputePoolTest, WorkIsSpreadOverThreadsWhenTasksBlock) {
  // Tasks that wait for each other can only finish if the pool really runs them on separate threads.
  ComputePool pool(3);
  std::mutex mu;
  std::set<std::thread::id> seen;
  std::atomic<int> arrived{0};
  pool.ParallelFor(3, [&](int64_t) {
    {
      std::lock_guard<std::mutex> lock(mu);
      seen.insert(std::this_thread::get_id());
    }
    arrived.fetch_add(1);
    // Bounded spin so that a serial pool fails the expectation below instead of hanging.
    for (int spin = 0; spin < 20000000 && arrived.load() < 3; ++spin) std::this_thread::yield();
  });
  EXPECT_GE(seen.size(), 2u);
}

TEST(ComputePoolTest, DefaultThreadsIsPositive) { EXPECT_GE(ComputePool::DefaultThreads(), 1); }

}  // namespace
}  // namespace sparseplan
