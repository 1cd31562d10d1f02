// Where binaries find the data the project installs beside them (the default models, the simulator's
// MJCF assets): <prefix>/share/sparseplan/ for binaries in <prefix>/bin/, located from the running
// executable, so an installed tree (cmake --install into any prefix, or the .deb) works without the
// source tree and wherever it was put. Binaries run from the build tree find nothing there and fall back
// to the source tree's copy, whose path they have compiled in.
#ifndef SPARSEPLAN_CLI_INSTALLED_DATA_H_
#define SPARSEPLAN_CLI_INSTALLED_DATA_H_

#include <string>
#include <string_view>

namespace sparseplan::cli {

// The installed copy of `relative` (a path under share/sparseplan, e.g. "models/pointmaze"):
// "<folder of the executable>/../share/sparseplan/<relative>" normalized (the bin-to-data path follows
// the build's GNUInstallDirs), when that exists; `fallback` otherwise, or when the executable cannot
// be located. Thread-safe; a few filesystem calls.
std::string InstalledDataPath(std::string_view relative, std::string_view fallback = "");

// The simulator's MJCF folder for a program's --assets flag: `flag` when given, else
// $SPARSEPLAN_SIM_ASSETS, else the installed copy (InstalledDataPath("sim/assets")), else "" (the sim
// library then uses the source tree's, whose path it has compiled in).
std::string SimAssetsDir(const std::string& flag);

}  // namespace sparseplan::cli

#endif  // SPARSEPLAN_CLI_INSTALLED_DATA_H_
