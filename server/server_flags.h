// ServerFlags: the sparseplan-server command line and its --config file, turned into the ServerOptions
// that PlanningServer::Start takes plus the settings only the binary uses (port files).
//
// A JSON config supplies defaults and flags given on the command line win. The config's keys are the
// long flag names without dashes ("listen", "max-batch-rows", ...); its values go through the same
// parser as flags, so they are validated identically. Every error is INVALID_ARGUMENT with a message
// that names the flag or the config key (the binary prints it and exits 2).
#ifndef SPARSEPLAN_SERVER_SERVER_FLAGS_H_
#define SPARSEPLAN_SERVER_SERVER_FLAGS_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/log.h"
#include "server/planning_server.h"

namespace sparseplan::server {

// The binary's settings after parsing.
struct ServerFlags {
  ServerOptions options;          // for PlanningServer::Start
  std::string port_file;          // --port-file: the bound gRPC port, written last ("": none)
  std::string http_port_file;     // --http-port-file: the JSON gateway's port ("": none)
  std::string metrics_port_file;  // --metrics-port-file: the metrics endpoint's port ("": none)
  LogOptions log;                 // --log-level, --log-format
};

// The binary's defaults: ServerOptions' own, except the metrics endpoint, which is on 127.0.0.1:9464.
ServerFlags DefaultServerFlags();

// What a command line asks for: to serve with `flags`, or (help non-empty: --help or --version) to print
// `help` on stdout and exit 0, in which case `flags` is unspecified.
struct ServerCommand {
  ServerFlags flags;
  std::string help;
};

// Parses `argv` (argv[0] the program name, as main gets it) over `defaults`: first the --config file
// when one is named, then the command line. Reads the key files (--api-key-file, --admin-key-file)
// into options.auth beside the --api-key / --admin-key values. INVALID_ARGUMENT naming the flag or key
// for an unknown flag or config key, a value out of range or of the wrong type, an unreadable or
// malformed config file, an unreadable key file, or a port file without its listener.
// REQUIRES: argv is not empty.
absl::StatusOr<ServerCommand> ParseServerFlags(const std::vector<std::string>& argv,
                                               const ServerFlags& defaults);

// The API keys in the file at `path`, one a line: trailing spaces and carriage returns are cut; empty
// lines and lines starting with '#' are skipped. INVALID_ARGUMENT "<flag>: cannot read key file
// '<path>'" when it cannot be opened (`flag` names the option that gave the path).
absl::StatusOr<std::vector<std::string>> ReadKeyFile(const std::string& path, const std::string& flag);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_SERVER_FLAGS_H_
