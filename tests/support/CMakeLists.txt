# tests/support: the one harness for tests that start a binary (STYLE.md 11): child processes with their
# output in files and bounded waits, and sparseplan-server on loopback. The binaries' paths are compiled in
# ($SPARSEPLAN_{SERVER,ROBOT,CLI}_BINARY override them). The library depends on sparseplan-server only; a
# test that starts sparseplan-robot or sparseplan adds that dependency itself.
add_library(sparseplan_test_support STATIC temp_dir.cc binaries.cc child_process.cc server_process.cc
  test_certificates.cc)
target_include_directories(sparseplan_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_test_support PUBLIC absl::status absl::statusor
  PRIVATE absl::strings nlohmann_json::nlohmann_json)
target_compile_definitions(sparseplan_test_support PRIVATE
  SPARSEPLAN_SERVER_BINARY="$<TARGET_FILE:sparseplan-server>"
  SPARSEPLAN_CLI_BINARY="$<TARGET_FILE:sparseplan>")
if(TARGET sparseplan-robot)
  target_compile_definitions(sparseplan_test_support PRIVATE
    SPARSEPLAN_ROBOT_BINARY="$<TARGET_FILE:sparseplan-robot>")
endif()
add_dependencies(sparseplan_test_support sparseplan-server)
