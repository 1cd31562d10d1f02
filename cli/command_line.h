// The command-line conventions every sparseplan binary shares (STYLE.md 15): --help and --version print
// on stdout and exit 0; a usage error (an unknown flag, a bad value, a missing required option or
// subcommand, extra arguments) prints the reason on stderr and exits 2, whichever CLI11 error it was
// (CLI11_PARSE would return CLI11's own codes, 105 to 115).
#ifndef SPARSEPLAN_CLI_COMMAND_LINE_H_
#define SPARSEPLAN_CLI_COMMAND_LINE_H_

#include <optional>
#include <string_view>

#include "CLI/CLI.hpp"

namespace sparseplan::cli {

inline constexpr int kUsageExit = 2;  // the exit status of every usage error

// Adds --version to `app`: when given, parsing throws CLI::CallForVersion carrying
// VersionLine(program) (cli/version.h), which ParseCommandLine and CLI::App::exit print on stdout with
// exit status 0. Call before parsing; for programs that run app.parse themselves.
void AddVersionFlag(CLI::App& app, std::string_view program);

// Adds --version (AddVersionFlag) and parses the command line into `app`. Returns nullopt when the
// program should go on, otherwise the status main returns at once: 0 after --help or --version (printed
// on stdout), kUsageExit after a usage error (printed on stderr, with a pointer to --help).
//   if (auto exit_status = cli::ParseCommandLine(app, argc, argv, "sparseplan-x")) return *exit_status;
std::optional<int> ParseCommandLine(CLI::App& app, int argc, char** argv, std::string_view program);

}  // namespace sparseplan::cli

#endif  // SPARSEPLAN_CLI_COMMAND_LINE_H_
