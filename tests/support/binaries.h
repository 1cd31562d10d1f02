// The binaries under test. Each path is $SPARSEPLAN_<NAME>_BINARY when that is set (to run the tests
// against another build), else the path CMake compiled in ($<TARGET_FILE:...>), else the bare name
// (not looked up on PATH: a child started with it exits with code 127).
#ifndef SPARSEPLAN_TESTS_SUPPORT_BINARIES_H_
#define SPARSEPLAN_TESTS_SUPPORT_BINARIES_H_

#include <string>

namespace sparseplan::testing {

// sparseplan-server ($SPARSEPLAN_SERVER_BINARY). Thread-safe.
std::string ServerBinary();
// sparseplan-robot ($SPARSEPLAN_ROBOT_BINARY); compiled in only when the sim is built. Thread-safe.
std::string RobotBinary();
// The sparseplan command-line tool ($SPARSEPLAN_CLI_BINARY). Thread-safe.
std::string CliBinary();

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_SUPPORT_BINARIES_H_
