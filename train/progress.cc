#include "train/progress.h"

#include <unistd.h>

#include <cmath>

#include "absl/strings/str_format.h"

namespace sparseplan::train {

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const int64_t s = static_cast<int64_t>(seconds + 0.5);
  if (s >= 3600) return absl::StrFormat("%dh%02dm", s / 3600, (s % 3600) / 60);
  if (s >= 60) return absl::StrFormat("%dm%02ds", s / 60, s % 60);
  return absl::StrFormat("%ds", s);
}

Progress::Progress(std::string title, int64_t total, int64_t start_step, const std::string& log_path)
    : title_(std::move(title)), total_(total), start_step_(start_step) {
  tty_ = isatty(fileno(stderr)) != 0;
  if (!log_path.empty()) log_ = std::fopen(log_path.c_str(), "a");
  start_ = last_draw_ = std::chrono::steady_clock::now();
}

Progress::~Progress() {
  if (tty_) std::fputc('\n', stderr);
  if (log_ != nullptr) std::fclose(log_);
}

double Progress::Elapsed() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Progress::Note(const std::string& line) {
  if (tty_) std::fprintf(stderr, "\r\033[K");
  std::fprintf(stderr, "%s\n", line.c_str());
  if (log_ != nullptr) {
    std::fprintf(log_, "%s\n", line.c_str());
    std::fflush(log_);
  }
}

void Progress::Update(int64_t step, double loss, int64_t tokens) {
  tokens_ += static_cast<double>(tokens);
  loss_ema_ = loss_ema_ < 0 ? loss : 0.95 * loss_ema_ + 0.05 * loss;
  const double elapsed = Elapsed();
  const double done = static_cast<double>(step - start_step_);
  const double rate = done > 0 ? tokens_ / elapsed : 0;
  const double eta = done > 0 ? elapsed / done * static_cast<double>(total_ - step) : -1;
  const auto now = std::chrono::steady_clock::now();
  if (tty_ && (now - last_draw_ > std::chrono::milliseconds(100) || step == total_)) {
    last_draw_ = now;
    const int width = 30;
    const int filled = static_cast<int>(width * static_cast<double>(step) / static_cast<double>(total_));
    std::string bar(filled, '#');
    bar.resize(width, '.');
    std::fprintf(stderr, "\r\033[K%s [%s] %lld/%lld loss %.5f  %.3g tok/s  ETA %s", title_.c_str(),
                 bar.c_str(), static_cast<long long>(step), static_cast<long long>(total_), loss_ema_, rate,
                 FormatDuration(eta).c_str());
    std::fflush(stderr);
  }
  if (log_ != nullptr && (step % log_every == 0 || step == total_)) {
    std::fprintf(log_, "%s step %lld/%lld loss %.6f (smoothed %.6f) tokens/s %.4g elapsed %s eta %s\n",
                 title_.c_str(), static_cast<long long>(step), static_cast<long long>(total_), loss,
                 loss_ema_, rate, FormatDuration(elapsed).c_str(), FormatDuration(eta).c_str());
    std::fflush(log_);
  }
}

}  // namespace sparseplan::train
