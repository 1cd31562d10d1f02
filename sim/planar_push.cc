#include "sim/planar_push.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <utility>

#include "sim/push_t.h"

namespace sparseplan::sim {
namespace {

constexpr double kSpacing = 0.05;   // boundary sampling
constexpr double kStandOff = 0.05;  // gap between pusher and object when lining up

void ToWorld(const Pose2& p, double bx, double by, double* wx, double* wy) {
  const double c = std::cos(p.angle), s = std::sin(p.angle);
  *wx = p.x + c * bx - s * by;
  *wy = p.y + s * bx + c * by;
}

void RotateToWorld(const Pose2& p, double bx, double by, double* wx, double* wy) {
  const double c = std::cos(p.angle), s = std::sin(p.angle);
  *wx = c * bx - s * by;
  *wy = s * bx + c * by;
}

double BoxDistance(const Box2& b, double x, double y) {
  const double dx = std::abs(x - b.cx) - b.hx, dy = std::abs(y - b.cy) - b.hy;
  const double outside = std::hypot(std::max(dx, 0.0), std::max(dy, 0.0));
  return outside + std::min(std::max(dx, dy), 0.0);
}

}  // namespace

double SignedDistance(const PlanarObject& object, double x, double y) {
  const Pose2& p = object.pose;
  const double c = std::cos(p.angle), s = std::sin(p.angle);
  const double bx = c * (x - p.x) + s * (y - p.y), by = -s * (x - p.x) + c * (y - p.y);
  double d = std::numeric_limits<double>::infinity();
  for (const Box2& b : object.boxes) d = std::min(d, BoxDistance(b, bx, by));
  return d;
}

std::vector<PlanarPushPlanner::Contact> PlanarPushPlanner::BoundaryPoints(const PlanarObject& object) {
  PlanarObject local = object;
  local.pose = Pose2{};
  std::vector<Contact> points;
  for (const Box2& b : object.boxes) {
    // Four edges: (normal, start corner, direction, length).
    const double edges[4][6] = {{1, 0, b.cx + b.hx, b.cy - b.hy, 0, 2 * b.hy},
                                {-1, 0, b.cx - b.hx, b.cy - b.hy, 0, 2 * b.hy},
                                {0, 1, b.cx - b.hx, b.cy + b.hy, 2 * b.hx, 0},
                                {0, -1, b.cx - b.hx, b.cy - b.hy, 2 * b.hx, 0}};
    for (const auto& e : edges) {
      const double length = std::hypot(e[4], e[5]);
      const int n = std::max(1, static_cast<int>(length / kSpacing));
      for (int i = 0; i < n; ++i) {
        const double t = (i + 0.5) / n;
        const double px = e[2] + t * e[4], py = e[3] + t * e[5];
        // Keep points on the union's outer boundary only.
        if (SignedDistance(local, px + 1e-3 * e[0], py + 1e-3 * e[1]) > 0)
          points.push_back({px, py, e[0], e[1]});
      }
    }
  }
  return points;
}

bool PlanarPushPlanner::Clear(double x, double y, const std::vector<PlanarObject>& obstacles,
                              double margin) const {
  for (const PlanarObject& o : obstacles) {
    if (SignedDistance(o, x, y) < options_.pusher_radius + margin) return false;
  }
  return true;
}

bool PlanarPushPlanner::SegmentClear(double x0, double y0, double x1, double y1,
                                     const std::vector<PlanarObject>& obstacles, double margin) const {
  const int n = std::max(2, static_cast<int>(std::hypot(x1 - x0, y1 - y0) / 0.05));
  for (int i = 1; i <= n; ++i) {
    const double t = static_cast<double>(i) / n;
    if (!Clear(x0 + t * (x1 - x0), y0 + t * (y1 - y0), obstacles, margin)) return false;
  }
  return true;
}

void PlanarPushPlanner::MoveTarget(double ax, double ay, double gx, double gy,
                                   const std::vector<PlanarObject>& obstacles, double* tx, double* ty) {
  const double margin = 0.03;
  const double limit = options_.table_half - options_.pusher_radius - 0.02;
  auto clamp_step = [&](double x, double y) {
    double dx = x - ax, dy = y - ay;
    const double norm = std::hypot(dx, dy);
    if (norm > options_.max_step) dx *= options_.max_step / norm, dy *= options_.max_step / norm;
    *tx = std::clamp(ax + dx, -limit, limit);
    *ty = std::clamp(ay + dy, -limit, limit);
  };
  if (SegmentClear(ax, ay, gx, gy, obstacles, margin)) {
    waypoint_ = -1;
    return clamp_step(gx, gy);
  }
  // Via one waypoint on rings around the obstacles: the shortest clear a -> w -> g, preferring the
  // waypoint already in use (hysteresis keeps the pusher from dithering between two ways round).
  std::vector<std::pair<double, double>> candidates;
  for (const PlanarObject& o : obstacles) {
    double radius = 0;
    for (const Box2& b : o.boxes)
      radius = std::max(radius, std::hypot(std::abs(b.cx) + b.hx, std::abs(b.cy) + b.hy));
    for (double ring : {radius + options_.pusher_radius + 0.1, radius + options_.pusher_radius + 0.35}) {
      for (int k = 0; k < 16; ++k) {
        const double phi = 2 * std::numbers::pi * k / 16;
        candidates.emplace_back(o.pose.x + ring * std::cos(phi), o.pose.y + ring * std::sin(phi));
      }
    }
  }
  int best = -1, nearest = -1;
  double best_cost = std::numeric_limits<double>::infinity(), nearest_cost = best_cost;
  for (size_t k = 0; k < candidates.size(); ++k) {
    const auto [wx, wy] = candidates[k];
    if (std::abs(wx) > limit || std::abs(wy) > limit || !Clear(wx, wy, obstacles, margin)) continue;
    const bool reachable = SegmentClear(ax, ay, wx, wy, obstacles, margin);
    const double to_w = std::hypot(wx - ax, wy - ay);
    if (reachable && SegmentClear(wx, wy, gx, gy, obstacles, margin)) {
      double cost = to_w + std::hypot(gx - wx, gy - wy);
      if (static_cast<int>(k) == waypoint_) cost -= 0.3;
      if (cost < best_cost) best_cost = cost, best = static_cast<int>(k);
    } else if (reachable) {
      // Fallback: the reachable waypoint that gets closest to the goal.
      const double cost = std::hypot(gx - wx, gy - wy);
      if (cost < nearest_cost) nearest_cost = cost, nearest = static_cast<int>(k);
    }
  }
  const int chosen = best >= 0 ? best : nearest;
  waypoint_ = chosen;
  if (chosen < 0) return clamp_step(gx, gy);  // boxed in: push through
  clamp_step(candidates[chosen].first, candidates[chosen].second);
}

void PlanarPushPlanner::PushTarget(double ax, double ay, const PlanarObject& object, const Pose2& goal,
                                   const std::vector<PlanarObject>& obstacles, double* tx, double* ty) {
  const std::vector<Contact> points = BoundaryPoints(object);
  // Stall detection: a pusher that has not moved for a while is wedged; ban its contact for a while.
  ++step_;
  stalled_ = std::hypot(ax - last_x_, ay - last_y_) < 0.004 ? stalled_ + 1 : 0;
  last_x_ = ax;
  last_y_ = ay;
  if (stalled_ >= 4 && contact_ >= 0) {
    banned_ = contact_;
    banned_until_ = step_ + 25;
    contact_ = -1;
    stalled_ = 0;
  }
  const double ex = goal.x - object.pose.x, ey = goal.y - object.pose.y;
  const double rho = options_.rotation_weight;
  const double ew = rho > 0 ? WrapAngle(goal.angle - object.pose.angle) * rho : 0.0;
  const double wanted = std::sqrt(ex * ex + ey * ey + ew * ew);
  const double r = options_.pusher_radius;
  const double limit = options_.table_half - r;
  std::vector<PlanarObject> everything = obstacles;
  everything.push_back(object);

  int best = -1;
  double best_score = -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < points.size(); ++i) {
    const Contact& c = points[i];
    double px, py, nx, ny;
    ToWorld(object.pose, c.px, c.py, &px, &py);
    RotateToWorld(object.pose, c.nx, c.ny, &nx, &ny);
    const double qx = px + nx * (r + kStandOff), qy = py + ny * (r + kStandOff);
    // Stand-off points need room to spare: concave corners of the T otherwise trap the pusher.
    if (std::abs(qx) > limit || std::abs(qy) > limit || !Clear(qx, qy, everything, 0.04)) continue;
    if (static_cast<int>(i) == banned_ && step_ < banned_until_) continue;
    // Pushing along -n at p: force f = -n, torque (p - c) x f; compare with the wanted motion.
    const double fx = -nx, fy = -ny;
    const double lever = (px - object.pose.x) * fy - (py - object.pose.y) * fx;
    double score;
    if (rho > 0) {
      const double torque = lever / rho;
      score = (fx * ex + fy * ey + torque * ew) / (std::sqrt(1 + torque * torque) * std::max(wanted, 1e-9));
    } else {
      // Translation only: push through the centre so the object does not spin away.
      score = (fx * ex + fy * ey) / std::max(wanted, 1e-9) - 0.5 * std::abs(lever);
    }
    if (static_cast<int>(i) == contact_) score += 0.25;  // hysteresis: keep pushing where we are
    if (score > best_score) best_score = score, best = static_cast<int>(i);
  }
  if (best < 0) {  // nowhere to push from: back off from the object
    MoveTarget(ax, ay, object.pose.x + 2 * (ax - object.pose.x), object.pose.y + 2 * (ay - object.pose.y),
               everything, tx, ty);
    contact_ = -1;
    return;
  }
  const Contact& c = points[best];
  double px, py, nx, ny;
  ToWorld(object.pose, c.px, c.py, &px, &py);
  RotateToWorld(object.pose, c.nx, c.ny, &nx, &ny);
  const double qx = px + nx * (r + kStandOff), qy = py + ny * (r + kStandOff);
  // Lined up when the pusher sits on the normal line behind p, close to the object.
  const double rel_x = ax - px, rel_y = ay - py;
  const double along = rel_x * nx + rel_y * ny, across = std::abs(-rel_x * ny + rel_y * nx);
  const bool lined_up = across < 0.06 && along > 0 && along < r + 0.12;
  if (lined_up && (contact_ == best || std::hypot(ax - qx, ay - qy) < 0.1)) {
    contact_ = best;
    const double depth = std::clamp(1.5 * wanted, 0.04, 0.35);
    *tx = std::clamp(px + nx * r - nx * depth, -limit, limit);
    *ty = std::clamp(py + ny * r - ny * depth, -limit, limit);
    return;
  }
  contact_ = best;
  if (std::hypot(ax - qx, ay - qy) < 0.25) {  // a small re-alignment next to the object: go straight
    *tx = std::clamp(qx, -limit, limit);
    *ty = std::clamp(qy, -limit, limit);
    return;
  }
  MoveTarget(ax, ay, qx, qy, everything, tx, ty);
}

}  // namespace sparseplan::sim
