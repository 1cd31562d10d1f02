// The bad-input table: each row mutates a valid Rank, Plan or Stream request and names the status code
// and a substring of the message (the field and the problem) it must get. server_bad_input_test sends
// every row over gRPC; gateway_bad_input_test sends the Rank and Plan rows over the JSON gateway.
#ifndef SPARSEPLAN_TESTS_SERVER_BAD_INPUT_TABLE_H_
#define SPARSEPLAN_TESTS_SERVER_BAD_INPUT_TABLE_H_

#include <grpcpp/grpcpp.h>

#include <functional>
#include <ostream>
#include <vector>

#include "sparseplan/v1/planner.pb.h"
#include "tests/server/request_builders.h"

namespace sparseplan::testing {

using Code = grpc::StatusCode;

enum class Rpc { kRank, kPlan, kStream };

// The requests a row may mutate. Stream rows send `stream` in order (by default: a valid open, then
// the observation at t = 0), then half-close.
struct Inputs {
  v1::RankRequest rank = MakeRankRequest(4, 1);
  v1::PlanRequest plan = MakePlanRequest(16, 1, 2);
  std::vector<v1::StreamRequest> stream = DefaultStream();

  static std::vector<v1::StreamRequest> DefaultStream() {
    v1::StreamRequest open;
    *open.mutable_open() = MakeOpenSession("bad-input", 16, 1, 2);
    return {open, MakeStreamObservation(0, 0, 0)};
  }
  v1::OpenSession& open() { return *stream[0].mutable_open(); }
};

struct Row {
  const char* name;
  Rpc rpc;
  std::function<void(Inputs&)> mutate;
  Code code;
  const char* message;  // a substring of the status message
};

inline std::ostream& operator<<(std::ostream& os, const Row& row) { return os << row.name; }

// Every row (names are unique test names).
std::vector<Row> BadInputRows();

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_SERVER_BAD_INPUT_TABLE_H_
