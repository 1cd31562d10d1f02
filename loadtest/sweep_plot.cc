#include "loadtest/sweep_plot.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace sparseplan::loadtest {

absl::Status WriteSweepPlot(const nlohmann::json& runs, const std::string& mode, const std::string& path) {
  // Axes: offered load (x, linear), latency ms (left, log10), refused share (dashed, 0..1 over the height).
  const int W = 720, H = 420, left = 70, right = 20, top = 30, bottom = 50;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  double max_rate = 0, lo = 1e9, hi = 0;
  for (const auto& r : runs) {
    max_rate = std::max(max_rate, r["open_loop_rate"].get<double>());
    for (const char* q : {"p50", "p99"}) {
      const double v = r["latency_ms"][q].get<double>();
      if (v > 0) lo = std::min(lo, v), hi = std::max(hi, v);
    }
  }
  if (hi <= 0) lo = 1, hi = 10;
  const double llo = std::floor(std::log10(lo)), lhi = std::max(llo + 1, std::ceil(std::log10(hi)));
  auto X = [&](double rate) {
    return left + static_cast<int>((W - left - right) * rate / std::max(max_rate, 1e-9));
  };
  auto Y = [&](double ms) {
    return top + static_cast<int>((H - top - bottom) *
                                  (1.0 - (std::log10(std::max(ms, 1e-3)) - llo) / (lhi - llo)));
  };
  auto Yshare = [&](double share) { return top + static_cast<int>((H - top - bottom) * (1.0 - share)); };
  cv::rectangle(img, {left, top}, {W - right, H - bottom}, cv::Scalar(0, 0, 0), 1);
  for (double e = llo; e <= lhi; e += 1) {
    cv::line(img, {left, Y(std::pow(10, e))}, {W - right, Y(std::pow(10, e))}, cv::Scalar(220, 220, 220), 1);
    cv::putText(img, absl::StrFormat("%g ms", std::pow(10, e)), {5, Y(std::pow(10, e)) + 4},
                cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1);
  }
  cv::putText(img, absl::StrFormat("offered load (requests/s, 0..%.1f)", max_rate), {left + 150, H - 15},
              cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1);
  cv::putText(img,
              absl::StrFormat(
                  "%s latency p50 (blue), p99 (red); gray dashed: not-OK share, 0..1 bottom to top", mode),
              {left, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  struct Series {
    const char* key;
    cv::Scalar color;
  };
  for (const Series& s : {Series{"p50", cv::Scalar(200, 80, 0)}, Series{"p99", cv::Scalar(0, 0, 200)}}) {
    cv::Point prev(-1, -1);
    for (const auto& r : runs) {
      const cv::Point p(X(r["open_loop_rate"].get<double>()), Y(r["latency_ms"][s.key].get<double>()));
      cv::circle(img, p, 3, s.color, cv::FILLED);
      if (prev.x >= 0) cv::line(img, prev, p, s.color, 2);
      prev = p;
    }
  }
  cv::Point prev(-1, -1);
  for (const auto& r : runs) {
    const int n = r["requests"].get<int>();
    const double share = n > 0 ? 1.0 - static_cast<double>(r["ok"].get<int>()) / n : 0.0;
    const cv::Point p(X(r["open_loop_rate"].get<double>()), Yshare(share));
    if (prev.x >= 0) {
      for (int k = 0; k < 10; k += 2) {
        cv::line(img, prev + (p - prev) * k / 10, prev + (p - prev) * (k + 1) / 10, cv::Scalar(120, 120, 120),
                 1);
      }
    }
    prev = p;
  }
  if (!cv::imwrite(path, img)) return absl::InternalError(absl::StrCat("--plot: cannot write ", path));
  return absl::OkStatus();
}

}  // namespace sparseplan::loadtest
