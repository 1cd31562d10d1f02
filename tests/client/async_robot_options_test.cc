// The async robot loop refuses bad options before it opens a session, naming the field
// (ValidateAsyncRobotOptions, client/async_robot_options.h).
#include <gtest/gtest.h>

#include "client/async_robot.h"
#include "tests/client/async_robot_fixture.h"
#include "tests/client/fakes.h"

namespace sparseplan::client {
namespace {

using testing::AsyncRobotTest;

TEST_F(AsyncRobotTest, BadOptionsNameTheField) {
  options.chunk_size_threshold = 1.5;
  auto report = Run(10);
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(report.status().message().find("chunk_size_threshold"), std::string::npos);
  options.chunk_size_threshold = 0.5;
  options.safe_action = {0.0f};
  report = Run(10);
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.status().message().find("safe_action"), std::string::npos);
  options.safe_action = {};
  options.latency_budget_fraction = 1.5;
  report = Run(10);
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.status().message().find("latency_budget_fraction"), std::string::npos);
}

}  // namespace
}  // namespace sparseplan::client
