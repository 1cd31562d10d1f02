#include "tests/support/binaries.h"

#include <stdlib.h>

#ifndef SPARSEPLAN_SERVER_BINARY
#define SPARSEPLAN_SERVER_BINARY "sparseplan-server"
#endif
#ifndef SPARSEPLAN_ROBOT_BINARY
#define SPARSEPLAN_ROBOT_BINARY "sparseplan-robot"
#endif
#ifndef SPARSEPLAN_CLI_BINARY
#define SPARSEPLAN_CLI_BINARY "sparseplan"
#endif

namespace sparseplan::testing {
namespace {

std::string Binary(const char* env, const char* compiled) {
  if (const char* v = getenv(env); v != nullptr && *v) return v;
  return compiled;
}

}  // namespace

std::string ServerBinary() { return Binary("SPARSEPLAN_SERVER_BINARY", SPARSEPLAN_SERVER_BINARY); }
std::string RobotBinary() { return Binary("SPARSEPLAN_ROBOT_BINARY", SPARSEPLAN_ROBOT_BINARY); }
std::string CliBinary() { return Binary("SPARSEPLAN_CLI_BINARY", SPARSEPLAN_CLI_BINARY); }

}  // namespace sparseplan::testing
