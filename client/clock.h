// Clock: the robot's monotonic time source, injected so that the control loop runs on a fake clock in
// tests. Times are durations since an arbitrary origin (never wall-clock time, never compared with
// another machine's clock).
#ifndef SPARSEPLAN_CLIENT_CLOCK_H_
#define SPARSEPLAN_CLIENT_CLOCK_H_

#include <chrono>
#include <thread>

#include "absl/time/time.h"

namespace sparseplan::client {

class Clock {
 public:
  virtual ~Clock() = default;
  // Monotonic time since this clock's origin.
  virtual absl::Duration Now() = 0;
  // Blocks until Now() >= t (returns at once when t is past).
  virtual void SleepUntil(absl::Duration t) = 0;
};

// std::chrono::steady_clock. Thread-safe.
class SteadyClock final : public Clock {
 public:
  absl::Duration Now() override {
    return absl::FromChrono(std::chrono::steady_clock::now().time_since_epoch());
  }
  void SleepUntil(absl::Duration t) override {
    const absl::Duration left = t - Now();
    if (left > absl::ZeroDuration()) std::this_thread::sleep_for(absl::ToChronoNanoseconds(left));
  }
};

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_CLOCK_H_
