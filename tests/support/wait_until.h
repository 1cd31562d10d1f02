// WaitUntil: polls a condition with a bound, for tests that wait on something another process does (a
// log growing, a replica taking a session, a certificate changing).
#ifndef SPARSEPLAN_TESTS_SUPPORT_WAIT_UNTIL_H_
#define SPARSEPLAN_TESTS_SUPPORT_WAIT_UNTIL_H_

#include <chrono>
#include <functional>
#include <thread>

namespace sparseplan::testing {

// True as soon as `done()` holds, checked every `poll`; false once `timeout` has passed without it.
inline bool WaitUntil(std::chrono::milliseconds timeout, const std::function<bool()>& done,
                      std::chrono::milliseconds poll = std::chrono::milliseconds(20)) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < until) {
    if (done()) return true;
    std::this_thread::sleep_for(poll);
  }
  return false;
}

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_SUPPORT_WAIT_UNTIL_H_
