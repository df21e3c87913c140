#include "rig/trajectory.hpp"

#include <cmath>

namespace rig {
namespace {

constexpr float kPi = 3.14159265358979323846f;

bool finite(float v) { return std::isfinite(v); }
bool finite(const Point3& p) { return finite(p.x) && finite(p.y) && finite(p.z); }

// Rounds half away from zero; the caller has bounded `value` well inside uint32 range.
uint32_t round_count(float value) { return static_cast<uint32_t>(std::floor(value + 0.5f)); }

float spacing_of(const ShapeParams& params) {
  return params.spacing == 0.0f ? kDefaultSpacingMm : params.spacing;
}

// T [u, v, 0] + c, with T the rotation about the x axis by phi.
Point3 rotate_about_x(float u, float v, const ShapeParams& params) {
  const float phi = params.rotation_x_deg * (kPi / 180.0f);
  const float cp = std::cos(phi);
  const float sp = std::sin(phi);
  return Point3{u + params.centre.x, cp * v + params.centre.y, sp * v + params.centre.z};
}

}  // namespace

uint32_t shape_point_count(const ShapeParams& params, TrajectoryError* error) {
  *error = TrajectoryError::kOk;
  if (params.shape == Shape::kWaypoints) return 0;
  if (!finite(params.start) || !finite(params.direction) || !finite(params.centre) ||
      !finite(params.radius) || !finite(params.rotation_x_deg) || !finite(params.spacing)) {
    *error = TrajectoryError::kNotFinite;
    return 0;
  }
  if (params.spacing < 0.0f) {
    *error = TrajectoryError::kBadSpacing;
    return 0;
  }
  const float spacing = spacing_of(params);
  float length = 0.0f;
  uint32_t minimum = 1;
  switch (params.shape) {
    case Shape::kLine: {
      const Point3& d = params.direction;
      length = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
      minimum = 1;
      break;
    }
    case Shape::kCircle:
      length = 2.0f * kPi * params.radius;
      minimum = 3;
      break;
    case Shape::kLemniscate:
      length = kLemniscateLengthPerRadius * params.radius;
      minimum = 4;
      break;
    case Shape::kWaypoints:
      break;
  }
  if (params.shape != Shape::kLine && params.radius <= 0.0f) {
    *error = TrajectoryError::kBadRadius;
    return 0;
  }
  const float ratio = length / spacing;
  if (!finite(ratio) || ratio > static_cast<float>(kMaxGeneratedPoints)) {
    *error = TrajectoryError::kTooManyPoints;
    return 0;
  }
  uint32_t n = round_count(ratio);
  if (n < minimum) n = minimum;
  const uint32_t count = params.shape == Shape::kLine ? n + 1 : n;
  if (count > kMaxGeneratedPoints) {
    *error = TrajectoryError::kTooManyPoints;
    return 0;
  }
  return count;
}

Point3 shape_point(const ShapeParams& params, uint32_t count, uint32_t k) {
  switch (params.shape) {
    case Shape::kLine: {
      const float t = static_cast<float>(k) / static_cast<float>(count - 1);
      return Point3{params.start.x + t * params.direction.x, params.start.y + t * params.direction.y,
                    params.start.z + t * params.direction.z};
    }
    case Shape::kCircle: {
      const float theta = 2.0f * kPi * static_cast<float>(k) / static_cast<float>(count);
      return rotate_about_x(params.radius * std::cos(theta), params.radius * std::sin(theta),
                            params);
    }
    case Shape::kLemniscate: {
      const float theta = 2.0f * kPi * static_cast<float>(k) / static_cast<float>(count);
      const float s = std::sin(theta);
      const float c = std::cos(theta);
      const float scale = params.radius / (1.0f + s * s);
      return rotate_about_x(scale * c, scale * s * c, params);
    }
    case Shape::kWaypoints:
      break;
  }
  return Point3{0, 0, 0};
}

TrajectoryError Trajectory::set_shape(const ShapeParams& params) {
  TrajectoryError error = TrajectoryError::kOk;
  const uint32_t count = shape_point_count(params, &error);
  if (error != TrajectoryError::kOk) return error;
  if (count == 0) return TrajectoryError::kEmpty;
  params_ = params;
  kind_ = TrajectoryKind::kTargets;
  count_ = count;
  return TrajectoryError::kOk;
}

TrajectoryError Trajectory::set_waypoints(const Point3* points, size_t count, bool append) {
  for (size_t i = 0; i < count; ++i) {
    if (!finite(points[i])) return TrajectoryError::kNotFinite;
  }
  const bool extend = append && kind_ == TrajectoryKind::kTargets && params_.shape == Shape::kWaypoints;
  const size_t base = extend ? count_ : 0;
  if (base + count > kMaxWaypoints) return TrajectoryError::kTooManyPoints;
  if (base + count == 0) return TrajectoryError::kEmpty;
  for (size_t i = 0; i < count; ++i) waypoints_[base + i] = points[i];
  params_ = ShapeParams{};
  kind_ = TrajectoryKind::kTargets;
  count_ = static_cast<uint32_t>(base + count);
  return TrajectoryError::kOk;
}

TrajectoryError Trajectory::set_digit_points(const Point3* targets, const uint8_t* digits,
                                             size_t count, uint8_t channels, bool append) {
  if (channels == 0 || channels > kMaxChannels) return TrajectoryError::kBadChannels;
  for (size_t i = 0; i < count; ++i) {
    if (!finite(targets[i])) return TrajectoryError::kNotFinite;
  }
  const bool extend = append && kind_ == TrajectoryKind::kDigits && channels_ == channels;
  const size_t base = extend ? count_ : 0;
  if (base + count > kMaxWaypoints) return TrajectoryError::kTooManyPoints;
  if (base + count == 0) return TrajectoryError::kEmpty;
  for (size_t i = 0; i < count; ++i) {
    waypoints_[base + i] = targets[i];
    for (uint8_t c = 0; c < kMaxChannels; ++c) {
      digits_[base + i][c] = c < channels ? digits[i * channels + c] : 0;
    }
  }
  params_ = ShapeParams{};
  kind_ = TrajectoryKind::kDigits;
  channels_ = channels;
  count_ = static_cast<uint32_t>(base + count);
  return TrajectoryError::kOk;
}

void Trajectory::clear() {
  params_ = ShapeParams{};
  kind_ = TrajectoryKind::kTargets;
  count_ = 0;
}

Point3 Trajectory::point(uint32_t k) const {
  if (params_.shape == Shape::kWaypoints) return waypoints_[k < kMaxWaypoints ? k : 0];
  return shape_point(params_, count_, k);
}

const uint8_t* Trajectory::digits(uint32_t k) const {
  if (kind_ != TrajectoryKind::kDigits) return nullptr;
  return digits_[k < kMaxWaypoints ? k : 0];
}

}  // namespace rig
