#include "tests/support/child_process.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "absl/strings/str_cat.h"

extern char** environ;

namespace sparseplan::testing {
namespace {

using Clock = std::chrono::steady_clock;

std::string Tail(const std::string& text, size_t n) {
  return text.size() <= n ? text : text.substr(text.size() - n);
}

// The test's environment with `overrides` set (replacing variables of the same name).
std::vector<std::string> ChildEnvironment(const std::vector<std::pair<std::string, std::string>>& overrides) {
  std::vector<std::string> env;
  for (char** e = environ; e != nullptr && *e != nullptr; ++e) {
    const std::string entry = *e;
    bool replaced = false;
    for (const auto& [name, value] : overrides) replaced = replaced || entry.rfind(name + "=", 0) == 0;
    if (!replaced) env.push_back(entry);
  }
  for (const auto& [name, value] : overrides) env.push_back(name + "=" + value);
  return env;
}

std::vector<char*> Pointers(std::vector<std::string>& strings) {
  std::vector<char*> out;
  for (std::string& s : strings) out.push_back(s.data());
  out.push_back(nullptr);
  return out;
}

}  // namespace

absl::StatusOr<std::unique_ptr<ChildProcess>> ChildProcess::Start(const ChildOptions& options) {
  if (options.binary.empty()) return absl::InvalidArgumentError("ChildOptions.binary is empty");
  auto child = std::unique_ptr<ChildProcess>(new ChildProcess());
  std::string dir = options.log_dir;
  if (dir.empty()) {
    child->own_dir_ = std::make_unique<TempDir>();
    dir = child->own_dir_->path();
  }
  child->stderr_path_ = dir + "/" + options.name + ".stderr";
  if (!options.merge_output) child->stdout_path_ = dir + "/" + options.name + ".stdout";

  // Everything the child needs is prepared before fork: the child of a threaded parent may only make
  // async-signal-safe calls.
  std::vector<std::string> argv_storage{options.binary};
  argv_storage.insert(argv_storage.end(), options.args.begin(), options.args.end());
  std::vector<std::string> env_storage = ChildEnvironment(options.env);
  std::vector<char*> argv = Pointers(argv_storage);
  std::vector<char*> envp = Pointers(env_storage);
  const int err = open(child->stderr_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  const int out = options.merge_output
                      ? err
                      : open(child->stdout_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  const int in = open("/dev/null", O_RDONLY | O_CLOEXEC);
  auto close_all = [&] {
    if (in >= 0) close(in);
    if (out >= 0 && out != err) close(out);
    if (err >= 0) close(err);
  };
  if (err < 0 || out < 0 || in < 0) {
    close_all();
    return absl::InternalError(absl::StrCat("open output files in ", dir, ": ", std::strerror(errno)));
  }
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    close_all();
    return absl::InternalError(absl::StrCat("fork: ", std::strerror(errno)));
  }
  if (pid == 0) {
    prctl(PR_SET_PDEATHSIG, SIGKILL);     // never outlive a crashed test
    if (getppid() != parent) _exit(127);  // the parent died before prctl took effect
    dup2(in, STDIN_FILENO);
    dup2(out, STDOUT_FILENO);
    dup2(err, STDERR_FILENO);
    execve(options.binary.c_str(), argv.data(), envp.data());
    _exit(127);
  }
  close_all();
  child->pid_ = pid;
  return child;
}

ChildProcess::~ChildProcess() {
  if (pid_ > 0 && !exit_code_) {
    kill(pid_, SIGKILL);
    Wait(std::chrono::seconds(5));
  }
}

void ChildProcess::Signal(int signal) {
  if (pid_ > 0 && !exit_code_) kill(pid_, signal);
}

std::optional<int> ChildProcess::Wait(std::chrono::milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  while (!exit_code_) {
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      break;
    }
    if (Clock::now() >= until) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return exit_code_;
}

int ChildProcess::Terminate(std::chrono::milliseconds grace) {
  Signal(SIGTERM);
  if (auto code = Wait(grace)) return *code;
  Signal(SIGKILL);
  return Wait(std::chrono::seconds(5)).value_or(-1);
}

std::string ChildProcess::Stdout() const {
  return stdout_path_.empty() ? std::string() : ReadFile(stdout_path_);
}
std::string ChildProcess::Stderr() const { return ReadFile(stderr_path_); }

absl::Status ChildProcess::PollUntil(const std::function<bool()>& done, const std::string& what,
                                     std::chrono::milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  for (;;) {
    if (done()) return absl::OkStatus();
    if (auto code = Wait(std::chrono::milliseconds(0))) {
      // It may have written what we wait for just before exiting.
      if (done()) return absl::OkStatus();
      return absl::FailedPreconditionError(
          absl::StrCat("exited with ", *code, " before ", what, "; stderr:\n", Tail(Stderr(), 4000)));
    }
    if (Clock::now() >= until) {
      return absl::DeadlineExceededError(
          absl::StrCat("no ", what, " within ", timeout.count(), " ms; stderr:\n", Tail(Stderr(), 4000)));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

absl::Status ChildProcess::WaitForOutput(const std::string& needle, std::chrono::milliseconds timeout) {
  return PollUntil(
      [&] {
        return Stderr().find(needle) != std::string::npos || Stdout().find(needle) != std::string::npos;
      },
      absl::StrCat("output \"", needle, "\""), timeout);
}

absl::StatusOr<int> ChildProcess::WaitForPortFile(const std::string& path,
                                                  std::chrono::milliseconds timeout) {
  int port = 0;
  const absl::Status st = PollUntil(
      [&] {
        // "<port>\n"; without the newline the write is not complete.
        const std::string text = ReadFile(path);
        port = !text.empty() && text.back() == '\n' ? std::atoi(text.c_str()) : 0;
        return port > 0;
      },
      absl::StrCat("port in ", path), timeout);
  if (!st.ok()) return st;
  return port;
}

absl::StatusOr<RunResult> RunToExit(const std::string& binary, const std::vector<std::string>& args,
                                    std::chrono::milliseconds timeout) {
  const auto start = Clock::now();
  auto child = ChildProcess::Start({.binary = binary, .args = args, .name = "run"});
  if (!child.ok()) return child.status();
  const std::optional<int> code = (*child)->Wait(timeout);
  RunResult r;
  r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  r.out = (*child)->Stdout();
  r.err = (*child)->Stderr();
  if (!code) {
    return absl::DeadlineExceededError(
        absl::StrCat(binary, " still running after ", timeout.count(), " ms; stderr:\n", Tail(r.err, 4000)));
  }
  r.exit_code = *code;
  return r;
}

}  // namespace sparseplan::testing
