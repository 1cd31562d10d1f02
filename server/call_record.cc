#include "server/call_record.h"

namespace sparseplan::server {

void CallRecorder::Report(absl::StatusCode code) {
  record_.code = code;
  record_.total_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_).count();
  if (observer_) observer_(record_);
}

}  // namespace sparseplan::server
