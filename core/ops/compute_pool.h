// ComputePool: the engine's fixed set of compute threads.
//
// The engine partitions work into tasks whose boundaries depend only on the problem (never on the
// thread count), so results are bitwise identical for any number of threads.
#ifndef SPARSEPLAN_CORE_OPS_COMPUTE_POOL_H_
#define SPARSEPLAN_CORE_OPS_COMPUTE_POOL_H_

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace sparseplan {

class ComputePool {
 public:
  // Starts num_threads - 1 workers; the calling thread of ParallelFor is the last one.
  // REQUIRES: num_threads >= 1.
  explicit ComputePool(int num_threads);
  ~ComputePool();
  ComputePool(const ComputePool&) = delete;
  ComputePool& operator=(const ComputePool&) = delete;

  int num_threads() const { return num_threads_; }

  // Runs fn(i) for every i in [0, n) and returns when all have finished. fn must be safe to run
  // concurrently for distinct i. Concurrent callers are served one at a time; a call made from inside
  // fn runs inline on the calling thread.
  void ParallelFor(int64_t n, const std::function<void(int64_t)>& fn);

  // Number of hardware threads (at least 1).
  static int DefaultThreads();

 private:
  void WorkerLoop();
  void RunTasks();

  const int num_threads_;
  std::vector<std::thread> workers_;

  std::mutex call_mu_;  // one ParallelFor at a time

  std::mutex mu_;
  std::condition_variable work_cv_;
  std::condition_variable done_cv_;
  uint64_t generation_ = 0;                           // guarded by mu_
  bool stop_ = false;                                 // guarded by mu_
  int active_workers_ = 0;                            // guarded by mu_
  const std::function<void(int64_t)>* fn_ = nullptr;  // guarded by mu_ for publication
  int64_t n_ = 0;
  std::atomic<int64_t> next_{0};
};

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_OPS_COMPUTE_POOL_H_
