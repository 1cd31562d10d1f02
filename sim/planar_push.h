// PlanarPushPlanner: the geometric core of the scripted experts. Given a rigid planar object made of
// boxes, its pose, a goal pose and obstacles, it chooses the next position target for a disc pusher:
// pick the boundary point whose push best produces the wanted motion (translation plus weighted
// rotation), walk around the object to stand behind it, then push; replanned every step.
#ifndef SPARSEPLAN_SIM_PLANAR_PUSH_H_
#define SPARSEPLAN_SIM_PLANAR_PUSH_H_

#include <cstdint>
#include <vector>

namespace sparseplan::sim {

struct Box2 {
  double cx = 0, cy = 0;  // centre in the object frame
  double hx = 0, hy = 0;  // half sizes
};

struct Pose2 {
  double x = 0, y = 0, angle = 0;
};

struct PlanarObject {
  std::vector<Box2> boxes;  // union of boxes, object frame
  Pose2 pose;
};

// Signed distance from world point (x, y) to the object (negative inside).
double SignedDistance(const PlanarObject& object, double x, double y);

class PlanarPushPlanner {
 public:
  struct Options {
    double pusher_radius = 0.15;
    double table_half = 2.56;      // targets stay inside the table
    double rotation_weight = 0.5;  // length scale turning angle error into wanted motion (0: ignore rotation)
    double max_step = 1.0;         // largest target offset per step
  };
  explicit PlanarPushPlanner(const Options& options) : options_(options) {}

  // Forgets the chosen contact (call at the start of an episode or when switching objects).
  void Reset() {
    contact_ = waypoint_ = banned_ = -1;
    stalled_ = 0;
  }

  // Next pusher target (world) to move `object` towards `goal` from pusher position (ax, ay).
  // `obstacles` are other objects the pusher should not run into.
  void PushTarget(double ax, double ay, const PlanarObject& object, const Pose2& goal,
                  const std::vector<PlanarObject>& obstacles, double* tx, double* ty);

  // Next target to move the pusher to (gx, gy) without touching `obstacles`.
  void MoveTarget(double ax, double ay, double gx, double gy, const std::vector<PlanarObject>& obstacles,
                  double* tx, double* ty);

 private:
  struct Contact {
    double px, py, nx, ny;  // object frame point on the boundary and outward normal
  };
  static std::vector<Contact> BoundaryPoints(const PlanarObject& object);
  bool Clear(double x, double y, const std::vector<PlanarObject>& obstacles, double margin) const;
  bool SegmentClear(double x0, double y0, double x1, double y1, const std::vector<PlanarObject>& obstacles,
                    double margin) const;

  Options options_;
  int contact_ = -1;   // index into the boundary points of the contact being pushed
  int waypoint_ = -1;  // index of the detour waypoint in use
  // Stall detection (PushTarget calls without pusher motion) and the contact it banned.
  int64_t step_ = 0;
  int stalled_ = 0;
  double last_x_ = 1e9, last_y_ = 1e9;
  int banned_ = -1;
  int64_t banned_until_ = 0;
};

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_PLANAR_PUSH_H_
