# Script mode (cmake -P), run at every build by the sparseplan_version_info target (cli/CMakeLists.txt):
# configures TEMPLATE into OUTPUT with
#   SPARSEPLAN_VERSION       = VERSION (the project version)
#   SPARSEPLAN_GIT_DESCRIBE  = GIT_DESCRIBE when given, else `git describe --always --dirty --tags` of
#                              SOURCE_DIR, else "unknown" (no git, or not a checkout: a source tarball)
# configure_file leaves OUTPUT untouched when its content is unchanged, so a build on the same commit
# recompiles nothing; a new commit recompiles one file and relinks the binaries.
foreach(var VERSION SOURCE_DIR TEMPLATE OUTPUT)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "WriteVersion.cmake: -D${var}=... is required")
  endif()
endforeach()

set(SPARSEPLAN_VERSION "${VERSION}")
set(SPARSEPLAN_GIT_DESCRIBE "${GIT_DESCRIBE}")
if(SPARSEPLAN_GIT_DESCRIBE STREQUAL "" AND GIT_EXECUTABLE AND EXISTS "${SOURCE_DIR}/.git")
  # --no-optional-locks: describe --dirty would otherwise refresh (write) the index, racing other git
  # commands in the same checkout.
  execute_process(
    COMMAND "${GIT_EXECUTABLE}" --no-optional-locks describe --always --dirty --tags
    WORKING_DIRECTORY "${SOURCE_DIR}"
    OUTPUT_VARIABLE SPARSEPLAN_GIT_DESCRIBE
    OUTPUT_STRIP_TRAILING_WHITESPACE
    ERROR_QUIET
    RESULT_VARIABLE git_result)
  if(NOT git_result EQUAL 0)
    set(SPARSEPLAN_GIT_DESCRIBE "")
  endif()
endif()
if(SPARSEPLAN_GIT_DESCRIBE STREQUAL "")
  set(SPARSEPLAN_GIT_DESCRIBE "unknown")
endif()
configure_file("${TEMPLATE}" "${OUTPUT}" @ONLY)
