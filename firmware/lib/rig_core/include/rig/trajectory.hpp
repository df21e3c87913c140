// Trajectory point generation, identical on host and board (thesis eq. 4.3-4.5), in float32.
// With spacing s and the rotation T about the x axis by phi:
//   line:       p(t) = p0 + t (a, b, c), n = max(1, round(|(a,b,c)| / s)) segments,
//               t_k = k / n, k = 0..n (n + 1 points, both ends included)
//   circle:     p(theta) = T [r cos, r sin, 0] + c, n = max(3, round(2 pi r / s)) points
//   lemniscate: p(theta) = T [r cos / (1 + sin^2), r sin cos / (1 + sin^2), 0] + c,
//               L = 5.24411510858424 r, n = max(4, round(L / s)) points
// closed curves use theta_k = 2 pi k / n, k = 0..n-1; round is half away from zero.
// Generated shapes are evaluated point by point (no storage); waypoints are stored.
//
// Two kinds of trajectory: targets (a shape or waypoints) that the board's model inverts point
// by point, and digits (a learned trajectory): one whole-digit vector per point, played as it
// is, with the target it aims at kept only for reports.
#pragma once

#include <cstddef>
#include <cstdint>

#include "rig/config.hpp"

namespace rig {

enum class Shape : uint8_t { kWaypoints = 0, kLine = 1, kCircle = 2, kLemniscate = 3 };
enum class TrajectoryKind : uint8_t { kTargets = 0, kDigits = 1 };

struct Point3 {
  float x, y, z;
};

struct ShapeParams {
  Shape shape = Shape::kWaypoints;
  Point3 start{0, 0, 0};      // line
  Point3 direction{0, 0, 0};  // line, t in [0, 1]
  Point3 centre{0, 0, 0};     // circle, lemniscate
  float radius = 0;           // mm
  float rotation_x_deg = 0;
  float spacing = 0;          // mm; 0 means kDefaultSpacingMm
};

enum class TrajectoryError : uint8_t {
  kOk = 0,
  kNotFinite,      // a parameter is NaN or infinite
  kBadSpacing,     // negative spacing
  kBadRadius,      // radius <= 0 for a circle or lemniscate
  kTooManyPoints,  // more than kMaxGeneratedPoints, or waypoints beyond kMaxWaypoints
  kEmpty,          // a waypoint list with no points
  kBadChannels,    // a digit point without exactly one digit per channel (1..kMaxChannels)
};

// Point count of a generated shape (0 for waypoints); sets *error when the parameters are
// invalid.
uint32_t shape_point_count(const ShapeParams& params, TrajectoryError* error);

// Point k (0 <= k < count) of a generated shape whose count is `count`.
Point3 shape_point(const ShapeParams& params, uint32_t count, uint32_t k);

// The trajectory the board plays: a generated shape or a bounded waypoint list.
class Trajectory {
 public:
  // Replaces the trajectory by a generated shape; on error the trajectory is unchanged.
  TrajectoryError set_shape(const ShapeParams& params);
  // Replaces (append = false) or extends the waypoint list; all or nothing.
  TrajectoryError set_waypoints(const Point3* points, size_t count, bool append);
  // Replaces or extends a digit trajectory: `count` targets and count x `channels` digits,
  // point by point. Extends only a digit trajectory of as many channels; all or nothing.
  TrajectoryError set_digit_points(const Point3* targets, const uint8_t* digits, size_t count,
                                   uint8_t channels, bool append);
  void clear();

  bool loaded() const { return count_ > 0; }
  TrajectoryKind kind() const { return kind_; }
  uint32_t point_count() const { return count_; }
  Point3 point(uint32_t k) const;
  // A digit trajectory's command at point k: channels() digits (nullptr for a target kind).
  const uint8_t* digits(uint32_t k) const;
  uint8_t channels() const { return kind_ == TrajectoryKind::kDigits ? channels_ : 0; }
  const ShapeParams& params() const { return params_; }
  const Point3* waypoints() const { return waypoints_; }

 private:
  ShapeParams params_;
  TrajectoryKind kind_ = TrajectoryKind::kTargets;
  uint8_t channels_ = 0;
  uint32_t count_ = 0;
  Point3 waypoints_[kMaxWaypoints] = {};  // waypoints, or a digit trajectory's targets
  uint8_t digits_[kMaxWaypoints][kMaxChannels] = {};
};

}  // namespace rig
