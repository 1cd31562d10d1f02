// ChildProcess: runs a real binary (sparseplan-server, sparseplan-robot, sparseplan) as a child for the
// end-to-end tests, with stdout and stderr captured in files and every wait bounded, so a hung child
// fails the test instead of hanging it.
#ifndef SPARSEPLAN_TESTS_CLIENT_CHILD_PROCESS_H_
#define SPARSEPLAN_TESTS_CLIENT_CHILD_PROCESS_H_

#include <sys/types.h>

#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace sparseplan::client::testing {

// The binaries under test: $SPARSEPLAN_<NAME>_BINARY when set, else the paths CMake compiled in.
std::string ServerBinary();
std::string RobotBinary();
std::string CliBinary();

// A fresh temporary folder, removed with everything in it when the object dies.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string File(const std::string& name) const { return path_ + "/" + name; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

class ChildProcess {
 public:
  // Starts `binary` with `args`; stdout and stderr go to files in `log_dir` named after `name`.
  static absl::StatusOr<std::unique_ptr<ChildProcess>> Start(const std::string& binary,
                                                             const std::vector<std::string>& args,
                                                             const std::string& log_dir,
                                                             const std::string& name);
  // SIGKILLs the child if it still runs.
  ~ChildProcess();

  pid_t pid() const { return pid_; }
  void Signal(int signal);
  // The exit code (128 + signal when killed by one), or nullopt if still running after `timeout`.
  std::optional<int> Wait(std::chrono::milliseconds timeout);
  std::string Stdout() const;
  std::string Stderr() const;

 private:
  ChildProcess() = default;
  pid_t pid_ = -1;
  std::optional<int> exit_code_;
  std::string stdout_path_, stderr_path_;
};

// Runs to completion (killed after `timeout`, which is then an error).
struct RunResult {
  int exit_code = -1;
  std::string out, err;
  double seconds = 0;
};
absl::StatusOr<RunResult> RunToExit(const std::string& binary, const std::vector<std::string>& args,
                                    std::chrono::milliseconds timeout);

// A sparseplan-server child on 127.0.0.1 (port 0 unless `port` is given), started with --no-calibrate
// and --port-file; Start returns once the port file holds the bound port.
class ServerProcess {
 public:
  static absl::StatusOr<std::unique_ptr<ServerProcess>> Start(const std::vector<std::string>& extra_args,
                                                              int port = 0);
  int port() const { return port_; }
  std::string target() const { return "127.0.0.1:" + std::to_string(port_); }
  ChildProcess& process() { return *child_; }
  // SIGTERM and a bounded wait; the exit code.
  int Stop();

 private:
  std::unique_ptr<TempDir> dir_;
  std::unique_ptr<ChildProcess> child_;
  int port_ = 0;
};

std::string ReadFile(const std::string& path);

}  // namespace sparseplan::client::testing

#endif  // SPARSEPLAN_TESTS_CLIENT_CHILD_PROCESS_H_
