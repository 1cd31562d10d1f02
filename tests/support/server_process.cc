#include "tests/support/server_process.h"

#include <signal.h>

#include <fstream>
#include <sstream>
#include <tuple>
#include <utility>

#include "absl/strings/str_cat.h"
#include "nlohmann/json.hpp"

namespace sparseplan::testing {
namespace {

absl::Status FromServer(const absl::Status& status) {
  return absl::Status(status.code(), absl::StrCat("sparseplan-server ", status.message()));
}

}  // namespace

absl::StatusOr<std::unique_ptr<ServerProcess>> ServerProcess::Start(const ServerOptions& options) {
  auto p = std::unique_ptr<ServerProcess>(new ServerProcess());
  p->dir_ = std::make_unique<TempDir>();
  const std::string grpc_port_file = p->dir_->File("grpc.port");
  const std::string http_port_file = p->dir_->File("http.port");
  const std::string metrics_port_file = p->dir_->File("metrics.port");
  // The listener settings as (flag, value) pairs: given as flags or as the keys of a --config file.
  std::vector<std::pair<std::string, std::string>> settings = {{"listen", options.listen},
                                                               {"port-file", grpc_port_file}};
  if (options.http) {
    settings.insert(settings.end(), {{"http-listen", "127.0.0.1:0"}, {"http-port-file", http_port_file}});
  }
  if (options.metrics) {
    settings.insert(settings.end(),
                    {{"metrics-listen", "127.0.0.1:0"}, {"metrics-port-file", metrics_port_file}});
  } else {
    settings.push_back({"metrics-listen", ""});
  }
  std::vector<std::string> args;
  if (!options.calibrate) args.push_back("--no-calibrate");
  if (options.via_config) {
    nlohmann::json config = nlohmann::json::object();
    for (const auto& [key, value] : settings) config[key] = value;
    // A number, as a hand-written config has it.
    if (options.threads > 0) config["threads"] = options.threads;
    const std::string config_file = p->dir_->File("config.json");
    std::ofstream(config_file) << config.dump(2);
    args.insert(args.end(), {"--config", config_file});
  } else {
    for (const auto& [key, value] : settings) args.insert(args.end(), {"--" + key, value});
    if (options.threads > 0) args.insert(args.end(), {"--threads", std::to_string(options.threads)});
  }
  args.insert(args.end(), options.args.begin(), options.args.end());

  auto child = ChildProcess::Start({.binary = options.binary,
                                    .args = args,
                                    .log_dir = p->dir_->path(),
                                    .name = "server",
                                    .merge_output = true});
  if (!child.ok()) return child.status();
  p->child_ = std::move(*child);
  // On an error, p's destructor kills the server.
  auto grpc_port = p->child_->WaitForPortFile(grpc_port_file, options.startup);
  if (!grpc_port.ok()) return FromServer(grpc_port.status());
  p->grpc_port_ = *grpc_port;
  // Written before the gRPC port file: already complete.
  for (auto [enabled, file, port] : {std::tuple{options.http, &http_port_file, &p->http_port_},
                                     std::tuple{options.metrics, &metrics_port_file, &p->metrics_port_}}) {
    if (!enabled) continue;
    auto read = p->child_->WaitForPortFile(*file, std::chrono::milliseconds(0));
    if (!read.ok()) return FromServer(read.status());
    *port = *read;
  }
  return p;
}

std::string ServerProcess::http_url(const std::string& path) const {
  return absl::StrCat("http://127.0.0.1:", http_port_, path);
}

std::string ServerProcess::metrics_url(const std::string& path) const {
  return absl::StrCat("http://127.0.0.1:", metrics_port_, path);
}

void ServerProcess::Signal(int signal) { child_->Signal(signal); }

std::optional<int> ServerProcess::WaitExit(std::chrono::milliseconds timeout) {
  return child_->Wait(timeout);
}

int ServerProcess::Stop(std::chrono::milliseconds grace) { return child_->Terminate(grace); }

std::string ServerProcess::Log() const { return child_->Stderr(); }

std::vector<std::string> ServerProcess::LogLines(const std::vector<std::string>& needles) const {
  std::vector<std::string> out;
  std::istringstream in(Log());
  std::string line;
  while (std::getline(in, line)) {
    bool all = true;
    for (const std::string& n : needles) all = all && line.find(n) != std::string::npos;
    if (all) out.push_back(line);
  }
  return out;
}

absl::StatusOr<int> RunServerToExit(const std::vector<std::string>& args, std::string* log,
                                    std::chrono::milliseconds timeout) {
  std::vector<std::string> full = args;
  bool has_metrics = false;
  for (const std::string& a : args) has_metrics = has_metrics || a.rfind("--metrics-listen", 0) == 0;
  if (!has_metrics) full.insert(full.end(), {"--metrics-listen", "127.0.0.1:0"});
  auto child =
      ChildProcess::Start({.binary = ServerBinary(), .args = full, .name = "server", .merge_output = true});
  if (!child.ok()) return child.status();
  const std::optional<int> code = (*child)->Wait(timeout);
  if (log != nullptr) *log = (*child)->Stderr();
  if (!code)
    return absl::DeadlineExceededError(
        absl::StrCat("sparseplan-server still running after ", timeout.count(), " ms"));
  return *code;
}

}  // namespace sparseplan::testing
