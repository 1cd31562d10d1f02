// ChildProcess: runs a real binary (sparseplan-server, sparseplan-robot, sparseplan) as a child of the
// test, with its stdout and stderr captured in files and every wait bounded, so a hung child fails the
// test instead of hanging it. RunToExit runs one to completion.
#ifndef SPARSEPLAN_TESTS_SUPPORT_CHILD_PROCESS_H_
#define SPARSEPLAN_TESTS_SUPPORT_CHILD_PROCESS_H_

#include <sys/types.h>

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "tests/support/temp_dir.h"

namespace sparseplan::testing {

struct ChildOptions {
  std::string binary = "";             // path of the executable (no PATH lookup); required
  std::vector<std::string> args = {};  // argv[1..]
  // Variables set in the child on top of the test's own environment (same name: this value wins).
  std::vector<std::pair<std::string, std::string>> env = {};
  std::string log_dir = "";    // where <name>.stdout and <name>.stderr go; "": a TempDir the child owns
  std::string name = "child";  // base name of the output files
  bool merge_output = false;   // stdout into the .stderr file too, interleaved as written (Stdout() is "")
};

// One child process. stdin is /dev/null; the child gets SIGKILL when the thread that started it ends (a
// crashed test leaves no server behind), so start children from a thread that outlives them. Not
// thread-safe: use one object from one thread at a time.
class ChildProcess {
 public:
  // Forks and execs options.binary. An exec failure is not an error here: the child exits with 127.
  // REQUIRES: options.binary is not empty; options.log_dir, when given, exists and outlives the object.
  static absl::StatusOr<std::unique_ptr<ChildProcess>> Start(const ChildOptions& options);
  // SIGKILLs the child if it still runs and reaps it.
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  pid_t pid() const { return pid_; }
  // Sends `signal` to the child; nothing once it has been reaped.
  void Signal(int signal);
  // Waits up to `timeout` (0: just polls) for the child to exit: its exit code (128 + signal when a
  // signal killed it), or nullopt while it still runs. Idempotent once it has exited.
  std::optional<int> Wait(std::chrono::milliseconds timeout);
  // SIGTERM, waits up to `grace`, then SIGKILL and waits up to 5 s more: the exit code, or -1 when it
  // still did not exit.
  int Terminate(std::chrono::milliseconds grace);
  // Everything the child wrote to stdout / stderr so far.
  std::string Stdout() const;
  std::string Stderr() const;
  // Waits up to `timeout` until stdout or stderr contains `needle`. FAILED_PRECONDITION when the child
  // exits first, DEADLINE_EXCEEDED after the timeout; both quote the end of its stderr.
  absl::Status WaitForOutput(const std::string& needle, std::chrono::milliseconds timeout);
  // Waits up to `timeout` until the file at `path` holds "<port>\n" (how sparseplan-server reports a
  // port it bound) and returns the port. Errors as WaitForOutput.
  absl::StatusOr<int> WaitForPortFile(const std::string& path, std::chrono::milliseconds timeout);

 private:
  ChildProcess() = default;
  // Polls `done` until it holds (OK), the child exits or `timeout` passes (errors naming `what`).
  absl::Status PollUntil(const std::function<bool()>& done, const std::string& what,
                         std::chrono::milliseconds timeout);

  pid_t pid_ = -1;
  std::optional<int> exit_code_;
  std::unique_ptr<TempDir> own_dir_;  // when options.log_dir was ""
  std::string stdout_path_, stderr_path_;
};

// What RunToExit saw.
struct RunResult {
  int exit_code = -1;  // 128 + signal when a signal killed the child
  std::string out;     // its stdout
  std::string err;     // its stderr
  double seconds = 0;  // wall time from start to exit
};

// Runs `binary` with `args` to completion. DEADLINE_EXCEEDED (quoting its stderr) when it still runs
// after `timeout`; it is then killed. Thread-safe (each call has its own child and files).
absl::StatusOr<RunResult> RunToExit(const std::string& binary, const std::vector<std::string>& args,
                                    std::chrono::milliseconds timeout);

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_SUPPORT_CHILD_PROCESS_H_
