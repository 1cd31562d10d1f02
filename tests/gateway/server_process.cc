#include "tests/gateway/server_process.h"

#include <fcntl.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace sparseplan::testing {
namespace {

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The port in a port file, or 0 while it is not (completely) written.
int ReadPort(const std::string& path) {
  int port = 0;
  std::string text = ReadAll(path);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  return absl::SimpleAtoi(text, &port) ? port : 0;
}

pid_t Spawn(const std::vector<std::string>& args, const std::string& log_path) {
  std::vector<char*> argv;
  std::string binary = SPARSEPLAN_SERVER_BINARY;
  argv.push_back(binary.data());
  std::vector<std::string> copy = args;
  for (std::string& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    prctl(PR_SET_PDEATHSIG, SIGKILL);  // never outlive a crashed test
    const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
      close(fd);
    }
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

}  // namespace

std::string MakeScratchDir() {
  std::string tmpl = ::testing::TempDir() + "/sparseplan-gateway-XXXXXX";
  const char* dir = mkdtemp(tmpl.data());
  return dir ? std::string(dir) : std::string();
}

absl::StatusOr<std::unique_ptr<ServerProcess>> ServerProcess::Start(const ServerProcessOptions& options) {
  auto p = std::unique_ptr<ServerProcess>(new ServerProcess());
  p->dir_ = MakeScratchDir();
  if (p->dir_.empty()) return absl::InternalError("cannot create a scratch folder");
  // Listener settings as (flag, value) pairs, given as flags or as the keys of a --config file.
  std::vector<std::pair<std::string, std::string>> settings = {
      {"listen", "127.0.0.1:0"}, {"port-file", p->dir_ + "/grpc.port"}, {"threads", "1"}};
  if (options.http) {
    settings.insert(settings.end(),
                    {{"http-listen", "127.0.0.1:0"}, {"http-port-file", p->dir_ + "/http.port"}});
  }
  if (options.metrics) {
    settings.insert(settings.end(),
                    {{"metrics-listen", "127.0.0.1:0"}, {"metrics-port-file", p->dir_ + "/metrics.port"}});
  } else {
    settings.push_back({"metrics-listen", ""});
  }
  std::vector<std::string> args = {"--no-calibrate"};
  if (options.via_config) {
    nlohmann::json config = nlohmann::json::object();
    for (const auto& [key, value] : settings) config[key] = value;
    config["threads"] = 1;  // a number, as a hand-written config would have it
    std::ofstream(p->dir_ + "/config.json") << config.dump(2);
    args.insert(args.end(), {"--config", p->dir_ + "/config.json"});
  } else {
    for (const auto& [key, value] : settings) args.insert(args.end(), {"--" + key, value});
  }
  args.insert(args.end(), options.args.begin(), options.args.end());
  p->pid_ = Spawn(args, p->dir_ + "/server.log");
  if (p->pid_ < 0) return absl::InternalError("fork failed");

  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (true) {
    // The gRPC port file is written last, once every listener is up.
    p->grpc_port_ = ReadPort(p->dir_ + "/grpc.port");
    if (p->grpc_port_ > 0) break;
    int status = 0;
    if (waitpid(p->pid_, &status, WNOHANG) == p->pid_) {
      p->pid_ = -1;
      return absl::InternalError(absl::StrCat("server exited during start; log:\n", p->Log()));
    }
    if (std::chrono::steady_clock::now() > give_up) {
      return absl::DeadlineExceededError(absl::StrCat("server did not start in 60 s; log:\n", p->Log()));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (options.http) p->http_port_ = ReadPort(p->dir_ + "/http.port");
  if (options.metrics) p->metrics_port_ = ReadPort(p->dir_ + "/metrics.port");
  return p;
}

ServerProcess::~ServerProcess() {
  if (pid_ > 0) {
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
  }
  std::error_code ec;
  if (!dir_.empty()) std::filesystem::remove_all(dir_, ec);
}

std::string ServerProcess::http_url(const std::string& path) const {
  return absl::StrCat("http://127.0.0.1:", http_port_, path);
}

std::string ServerProcess::metrics_url(const std::string& path) const {
  return absl::StrCat("http://127.0.0.1:", metrics_port_, path);
}

void ServerProcess::Signal(int signo) {
  if (pid_ > 0) kill(pid_, signo);
}

int ServerProcess::WaitExit(double timeout_s) {
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (pid_ > 0) {
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }
    if (std::chrono::steady_clock::now() > give_up) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return -1;
}

std::string ServerProcess::Log() const { return ReadAll(dir_ + "/server.log"); }

int RunServerToExit(const std::vector<std::string>& args, std::string* log) {
  const std::string dir = MakeScratchDir();
  const pid_t pid = Spawn(args, dir + "/server.log");
  int status = 0;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (waitpid(pid, &status, WNOHANG) != pid) {
    if (std::chrono::steady_clock::now() > give_up) {
      kill(pid, SIGKILL);  // it was expected to refuse its flags, not to serve
      waitpid(pid, &status, 0);
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  *log = ReadAll(dir + "/server.log");
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace sparseplan::testing
