// Progress: the trainer's progress report. On a terminal a one-line bar (step, loss, tokens/s, ETA) is
// redrawn in place on stderr; every report also goes to a log file as one line, so a run in the background
// leaves a readable record.
#ifndef SPARSEPLAN_TRAIN_PROGRESS_H_
#define SPARSEPLAN_TRAIN_PROGRESS_H_

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

namespace sparseplan::train {

class Progress {
 public:
  // `log_path` "" disables the log file. `total` > 0 steps. `start_step` > 0 when resuming.
  Progress(std::string title, int64_t total, int64_t start_step, const std::string& log_path);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // Reports step `step` (1-based, completed) with its loss and the tokens it processed. The terminal bar
  // redraws at most 10 times a second; the log gets a line every `log_every` steps and at the end.
  void Update(int64_t step, double loss, int64_t tokens);
  // Writes a free-form line to the log (and stderr).
  void Note(const std::string& line);
  // Seconds since construction.
  double Elapsed() const;

  int log_every = 50;

 private:
  std::string title_;
  int64_t total_, start_step_;
  std::FILE* log_ = nullptr;
  bool tty_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
  double tokens_ = 0, loss_ema_ = -1;
};

// "1h02m", "3m12s", "42s".
std::string FormatDuration(double seconds);

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_PROGRESS_H_
