#include "cli/version.h"

namespace sparseplan::cli {

std::string VersionLine(std::string_view program) {
  std::string line(program);
  line.append(" ").append(ProjectVersion()).append(" (git ").append(GitDescribe()).append(")");
  return line;
}

}  // namespace sparseplan::cli
