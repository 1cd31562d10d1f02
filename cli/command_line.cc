#include "cli/command_line.h"

#include <string>

#include "cli/version.h"

namespace sparseplan::cli {

void AddVersionFlag(CLI::App& app, std::string_view program) {
  app.set_version_flag("--version", VersionLine(program), "print the version and exit");
}

std::optional<int> ParseCommandLine(CLI::App& app, int argc, char** argv, std::string_view program) {
  AddVersionFlag(app, program);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI::App::exit prints help and version on stdout (status 0) and errors on stderr (non-zero).
    return app.exit(e) == 0 ? 0 : kUsageExit;
  }
  return std::nullopt;
}

}  // namespace sparseplan::cli
