# cli/: what every binary's command line shares (STYLE.md 15): --version from the project version and
# git describe, usage errors exiting 2, and the installed data folder (share/sparseplan) found from the
# executable. Linked by the *_main.cc files only, never by the libraries under them.
find_package(CLI11 CONFIG REQUIRED)

# The version is generated at every build (cmake/WriteVersion.cmake), but rewritten only when it changes:
# a new commit recompiles version_info.cc alone and relinks the binaries.
set(SPARSEPLAN_GIT_DESCRIBE "" CACHE STRING
  "git description printed by --version (empty: git describe of the source tree at build time)")
find_package(Git QUIET)
set(VERSION_INFO_CC ${CMAKE_CURRENT_BINARY_DIR}/version_info.cc)
add_custom_target(sparseplan_version_info
  COMMAND ${CMAKE_COMMAND} -DVERSION=${PROJECT_VERSION} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DGIT_EXECUTABLE=${GIT_EXECUTABLE} -DGIT_DESCRIBE=${SPARSEPLAN_GIT_DESCRIBE}
    -DTEMPLATE=${CMAKE_CURRENT_SOURCE_DIR}/version_info.cc.in -DOUTPUT=${VERSION_INFO_CC}
    -P ${PROJECT_SOURCE_DIR}/cmake/WriteVersion.cmake
  BYPRODUCTS ${VERSION_INFO_CC}
  VERBATIM)

# share/sparseplan relative to bin/ in the install tree ("../share/sparseplan" for the usual layout).
file(RELATIVE_PATH bin_to_data ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_DATADIR}/sparseplan)

add_library(sparseplan_cli_support command_line.cc version.cc installed_data.cc ${VERSION_INFO_CC})
add_dependencies(sparseplan_cli_support sparseplan_version_info)
target_include_directories(sparseplan_cli_support PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(sparseplan_cli_support PRIVATE SPARSEPLAN_BIN_TO_DATA_DIR="${bin_to_data}")
target_link_libraries(sparseplan_cli_support PUBLIC CLI11::CLI11)
