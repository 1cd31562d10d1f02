// The build's version, as every binary's --version prints it: the project version (CMakeLists.txt's
// project(VERSION)) and the git description of the tree it was built from. Both are compiled into one
// generated file (cli/version_info.cc.in), refreshed at every build, so a new commit relinks the
// binaries without recompiling anything else.
#ifndef SPARSEPLAN_CLI_VERSION_H_
#define SPARSEPLAN_CLI_VERSION_H_

#include <string>
#include <string_view>

namespace sparseplan::cli {

// "0.1.0": the project version.
std::string_view ProjectVersion();

// `git describe --always --dirty --tags` at build time ("v0.1.0-12-gabcdef0", "9c47837-dirty"), the
// SPARSEPLAN_GIT_DESCRIBE cache variable when set (builds from a copy without .git, such as the image),
// or "unknown".
std::string_view GitDescribe();

// "<program> 0.1.0 (git 9c47837-dirty)": the line --version prints.
std::string VersionLine(std::string_view program);

}  // namespace sparseplan::cli

#endif  // SPARSEPLAN_CLI_VERSION_H_
