// ValidateLoadgenOptions: the flag combinations sparseplan-loadgen refuses (exit 2), each naming its flag.
#include "loadtest/loadgen_options.h"

#include <vector>

#include "gtest/gtest.h"

namespace sparseplan::loadtest {
namespace {

TEST(LoadgenOptionsTest, DefaultsAndEachModeAloneAreValid) {
  LoadgenOptions o;
  EXPECT_TRUE(ValidateLoadgenOptions(o).ok());
  o.mode = "stream";
  o.period_ms = 50;
  EXPECT_TRUE(ValidateLoadgenOptions(o).ok());
  o = LoadgenOptions();
  o.sweep_rates = {1, 2};
  o.plot = "/tmp/sweep.png";
  EXPECT_TRUE(ValidateLoadgenOptions(o).ok());
}

TEST(LoadgenOptionsTest, RefusedCombinationsNameTheirFlag) {
  struct Case {
    LoadgenOptions options;
    const char* flag;
  };
  std::vector<Case> cases(4);
  cases[0].options.plot = "x.png", cases[0].flag = "--plot";
  cases[1].options.mode = "stream", cases[1].options.sweep_rates = {1}, cases[1].flag = "--sweep-rates";
  cases[2].options.period_ms = 10, cases[2].options.rate = 5, cases[2].flag = "--period-ms";
  cases[3].options.mode = "stream", cases[3].options.rate = 5, cases[3].flag = "--rate";
  for (const Case& c : cases) {
    const absl::Status st = ValidateLoadgenOptions(c.options);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << c.flag;
    EXPECT_NE(st.message().find(c.flag), absl::string_view::npos) << st.message();
  }
}

}  // namespace
}  // namespace sparseplan::loadtest
