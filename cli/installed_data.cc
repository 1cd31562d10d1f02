#include "cli/installed_data.h"

#include <cstdlib>
#include <filesystem>
#include <system_error>

#ifndef SPARSEPLAN_BIN_TO_DATA_DIR
#error "SPARSEPLAN_BIN_TO_DATA_DIR must name share/sparseplan relative to bin/ (cli/CMakeLists.txt)"
#endif

namespace sparseplan::cli {

std::string InstalledDataPath(std::string_view relative, std::string_view fallback) {
  std::error_code error;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", error);
  if (error) return std::string(fallback);
  const std::filesystem::path installed =
      (exe.parent_path() / SPARSEPLAN_BIN_TO_DATA_DIR / relative).lexically_normal();
  if (!std::filesystem::exists(installed, error)) return std::string(fallback);
  return installed.string();
}

std::string SimAssetsDir(const std::string& flag) {
  if (!flag.empty()) return flag;
  if (const char* env = std::getenv("SPARSEPLAN_SIM_ASSETS"); env != nullptr && *env != '\0') return env;
  return InstalledDataPath("sim/assets");
}

}  // namespace sparseplan::cli
