#include "bench/eval/report.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"

namespace sparseplan::eval {
namespace {

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos)), hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (v[hi] - v[lo]) * (pos - static_cast<double>(lo));
}

}  // namespace

std::string Cell::label() const {
  if (planner == "sim-state") return "sim-state";
  if (cls) return absl::StrCat(model, " / ", planner);
  return absl::StrFormat("%s / %s / drop %.0f%%", model, planner, 100 * drop_ratio);
}

CellSummary Summarize(const std::vector<EpisodeRecord>& episodes) {
  CellSummary s;
  std::vector<double> steps;
  double distance = 0;
  for (const auto& e : episodes) {
    const EpisodeResult& r = e.result;
    ++s.episodes;
    s.reached += r.reached;
    s.final_success += r.final_success;
    s.stopped += r.stopped;
    distance += r.final_distance;
    steps.insert(steps.end(), r.plan_seconds.begin(), r.plan_seconds.end());
    s.kept_tokens = r.kept_tokens;
    s.env_steps += r.env_steps;
    s.underruns += r.underruns;
    s.stale_rows += r.stale_rows;
  }
  s.reached_rate = WilsonInterval(s.reached, s.episodes);
  s.final_rate = WilsonInterval(s.final_success, s.episodes);
  s.median_step_s = Quantile(steps, 0.5);
  s.p99_step_s = Quantile(steps, 0.99);
  s.mean_step_s = steps.empty() ? 0 : std::accumulate(steps.begin(), steps.end(), 0.0) / steps.size();
  s.mean_final_distance = episodes.empty() ? 0 : distance / episodes.size();
  return s;
}

nlohmann::json CellJson(const Cell& cell, const CellSummary& s, const std::vector<EpisodeRecord>& episodes) {
  nlohmann::json eps = nlohmann::json::array();
  for (const auto& e : episodes) {
    const EpisodeResult& r = e.result;
    eps.push_back({{"episode", e.episode},
                   {"reset_seed", e.reset_seed},
                   {"goal_seed", e.goal_seed},
                   {"reached", r.reached},
                   {"final", r.final_success},
                   {"stopped", r.stopped},
                   {"initial_distance", r.initial_distance},
                   {"final_distance", r.final_distance},
                   {"min_distance", r.min_distance},
                   {"mpc_steps", r.mpc_steps},
                   {"env_steps", r.env_steps},
                   {"underruns", r.underruns},
                   {"stale_rows", r.stale_rows},
                   {"plan_seconds", r.plan_seconds},
                   {"predicted_costs", r.predicted_costs},
                   {"observed_costs", r.observed_costs}});
  }
  auto rate = [](const RateInterval& r) {
    return nlohmann::json{{"rate", r.rate}, {"low", r.low}, {"high", r.high}};
  };
  return {{"model", cell.model},
          {"planner", cell.planner},
          {"drop_ratio", cell.drop_ratio},
          {"cls", cell.cls},
          {"stop_cost", cell.stop_cost},
          {"label", cell.label()},
          {"episodes", s.episodes},
          {"reached", s.reached},
          {"final", s.final_success},
          {"stopped", s.stopped},
          {"reached_rate", rate(s.reached_rate)},
          {"final_rate", rate(s.final_rate)},
          {"median_step_seconds", s.median_step_s},
          {"mean_step_seconds", s.mean_step_s},
          {"p99_step_seconds", s.p99_step_s},
          {"mean_final_distance", s.mean_final_distance},
          {"kept_tokens", s.kept_tokens},
          {"env_steps", s.env_steps},
          {"underruns", s.underruns},
          {"stale_rows", s.stale_rows},
          {"episode_results", eps}};
}

std::string MarkdownTable(const std::vector<Cell>& cells, const std::vector<CellSummary>& summaries,
                          bool realtime) {
  std::string md =
      "| model | planner | drop | tokens | reached | 95% CI | final | stopped | s / MPC step (median) | "
      "mean final distance |";
  md += realtime ? " underruns |\n" : "\n";
  md += "|---|---|---|---|---|---|---|---|---|---|";
  md += realtime ? "---|\n" : "\n";
  for (size_t i = 0; i < cells.size(); ++i) {
    const Cell& c = cells[i];
    const CellSummary& s = summaries[i];
    const std::string drop =
        c.planner == "sim-state" || c.cls ? "-" : absl::StrFormat("%.0f%%", 100 * c.drop_ratio);
    absl::StrAppendFormat(
        &md, "| %s | %s | %s | %s | %d/%d (%.0f%%) | %.0f-%.0f%% | %d/%d (%.0f%%) | %d | %.3f | %.2f |",
        c.planner == "sim-state" ? "-" : c.model, c.planner, drop,
        c.planner == "sim-state" ? "-" : absl::StrCat(s.kept_tokens), s.reached, s.episodes,
        100 * s.reached_rate.rate, 100 * s.reached_rate.low, 100 * s.reached_rate.high, s.final_success,
        s.episodes, 100 * s.final_rate.rate, s.stopped, s.median_step_s, s.mean_final_distance);
    if (realtime) {
      absl::StrAppendFormat(&md, " %lld of %lld (%.1f%%) |", static_cast<long long>(s.underruns),
                            static_cast<long long>(s.env_steps),
                            s.env_steps ? 100.0 * s.underruns / s.env_steps : 0.0);
    }
    md += "\n";
  }
  return md;
}

namespace {

// A line plot: x = drop ratio in [0, 1], y in [0, y_max]; each series with optional error bars.
struct Series {
  std::string name;
  std::vector<double> x, y, lo, hi;
};

cv::Mat Plot(const std::string& title, const std::string& y_label, double y_max,
             const std::vector<Series>& series) {
  const int W = 760, Hh = 480, L = 70, R = 230, T = 40, B = 50;
  cv::Mat img(Hh, W, CV_8UC3, cv::Scalar(255, 255, 255));
  const auto px = [&](double x) { return static_cast<int>(L + x * (W - L - R)); };
  const auto py = [&](double y) { return static_cast<int>(Hh - B - (y / y_max) * (Hh - T - B)); };
  cv::rectangle(img, {L, T}, {W - R, Hh - B}, cv::Scalar(0, 0, 0), 1);
  for (int i = 0; i <= 10; ++i) {
    const double x = i / 10.0;
    cv::line(img, {px(x), Hh - B}, {px(x), Hh - B + 4}, cv::Scalar(0, 0, 0));
    if (i % 2 == 0)
      cv::putText(img, absl::StrFormat("%.1f", x), {px(x) - 10, Hh - B + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                  cv::Scalar(0, 0, 0));
  }
  for (int i = 0; i <= 5; ++i) {
    const double y = y_max * i / 5.0;
    cv::line(img, {L - 4, py(y)}, {L, py(y)}, cv::Scalar(0, 0, 0));
    cv::line(img, {L, py(y)}, {W - R, py(y)}, cv::Scalar(225, 225, 225));
    cv::putText(img, absl::StrFormat("%.3g", y), {8, py(y) + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0));
  }
  cv::putText(img, title, {L, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0), 1);
  cv::putText(img, "drop ratio", {(L + W - R) / 2 - 30, Hh - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(0, 0, 0));
  cv::putText(img, y_label, {L, T - 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(80, 80, 80));
  static const cv::Scalar kColors[] = {{180, 119, 31},  {14, 127, 255}, {44, 160, 44},   {40, 39, 214},
                                       {189, 103, 148}, {75, 86, 140},  {194, 119, 227}, {127, 127, 127}};
  for (size_t s = 0; s < series.size(); ++s) {
    const cv::Scalar color = kColors[s % 8];
    const Series& sr = series[s];
    for (size_t i = 0; i < sr.x.size(); ++i) {
      cv::circle(img, {px(sr.x[i]), py(sr.y[i])}, 3, color, cv::FILLED);
      if (i < sr.lo.size()) cv::line(img, {px(sr.x[i]), py(sr.lo[i])}, {px(sr.x[i]), py(sr.hi[i])}, color, 1);
      if (i > 0) cv::line(img, {px(sr.x[i - 1]), py(sr.y[i - 1])}, {px(sr.x[i]), py(sr.y[i])}, color, 2);
    }
    cv::line(img, {W - R + 10, T + 12 + 18 * static_cast<int>(s)},
             {W - R + 30, T + 12 + 18 * static_cast<int>(s)}, color, 2);
    cv::putText(img, sr.name, {W - R + 34, T + 16 + 18 * static_cast<int>(s)}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0));
  }
  return img;
}

}  // namespace

absl::Status WritePlots(const std::string& dir, const std::vector<Cell>& cells,
                        const std::vector<CellSummary>& summaries) {
  std::map<std::string, Series> success, time;
  std::vector<std::string> order;
  double t_max = 0;
  for (size_t i = 0; i < cells.size(); ++i) {
    const Cell& c = cells[i];
    const CellSummary& s = summaries[i];
    const std::string name = c.planner == "sim-state" ? "sim-state" : absl::StrCat(c.model, " ", c.planner);
    if (!success.count(name)) order.push_back(name);
    std::vector<double> xs = {c.drop_ratio};
    if (c.cls || c.planner == "sim-state") xs = {0.0, 0.9};  // flat reference line
    for (double x : xs) {
      Series& a = success[name];
      a.name = name;
      a.x.push_back(x);
      a.y.push_back(s.reached_rate.rate);
      a.lo.push_back(s.reached_rate.low);
      a.hi.push_back(s.reached_rate.high);
      Series& b = time[name];
      b.name = name;
      b.x.push_back(x);
      b.y.push_back(s.median_step_s);
      t_max = std::max(t_max, s.median_step_s);
    }
  }
  std::vector<Series> a, b;
  for (const auto& n : order) {
    a.push_back(success[n]);
    b.push_back(time[n]);
  }
  if (!cv::imwrite(dir + "/success.png",
                   Plot("success (reached) vs drop ratio, 95% Wilson intervals", "success", 1.0, a)))
    return absl::InternalError(absl::StrCat("could not write ", dir, "/success.png"));
  if (!cv::imwrite(dir + "/time.png", Plot("time per MPC step vs drop ratio (median)", "seconds",
                                           std::max(t_max * 1.1, 1e-3), b)))
    return absl::InternalError(absl::StrCat("could not write ", dir, "/time.png"));
  return absl::OkStatus();
}

absl::Status WriteContactSheet(const std::string& path, const std::vector<uint8_t>& goal_rgb,
                               const std::vector<std::vector<uint8_t>>& frames, int image_size, int every) {
  std::vector<const std::vector<uint8_t>*> tiles = {&goal_rgb};
  for (size_t i = 0; i < frames.size() && tiles.size() < 48; i += std::max(every, 1))
    tiles.push_back(&frames[i]);
  if (!frames.empty() && tiles.back() != &frames.back() && tiles.size() < 49) tiles.push_back(&frames.back());
  const int cols = 8, rows = static_cast<int>((tiles.size() + cols - 1) / cols),
            tile = std::max(image_size, 96);
  cv::Mat sheet(rows * (tile + 4), cols * (tile + 4), CV_8UC3, cv::Scalar(255, 255, 255));
  for (size_t i = 0; i < tiles.size(); ++i) {
    cv::Mat rgb(image_size, image_size, CV_8UC3, const_cast<uint8_t*>(tiles[i]->data())), bgr, big;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    cv::resize(bgr, big, {tile, tile}, 0, 0, cv::INTER_NEAREST);
    const int r = static_cast<int>(i) / cols, c = static_cast<int>(i) % cols;
    big.copyTo(sheet(cv::Rect(c * (tile + 4) + 2, r * (tile + 4) + 2, tile, tile)));
    const std::string label = i == 0 ? "goal" : absl::StrCat("t=", (i - 1) * every);
    cv::putText(sheet, label, {c * (tile + 4) + 5, r * (tile + 4) + 14}, cv::FONT_HERSHEY_SIMPLEX, 0.35,
                i == 0 ? cv::Scalar(0, 160, 0) : cv::Scalar(255, 255, 255), 1);
  }
  if (!cv::imwrite(path, sheet)) return absl::InternalError(absl::StrCat("could not write ", path));
  return absl::OkStatus();
}

}  // namespace sparseplan::eval
