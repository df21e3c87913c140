// Trajectory points against the equations of the shared spec (thesis eq. 4.3-4.5), computed
// here independently in double precision.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "rig/playback.hpp"
#include "rig/trajectory.hpp"

namespace {

using rig::Point3;
using rig::Shape;
using rig::ShapeParams;
using rig::Trajectory;
using rig::TrajectoryError;

constexpr double kPi = 3.14159265358979323846;
constexpr float kTolMm = 1e-3f;

long round_half_away(double v) { return static_cast<long>(v < 0 ? -std::floor(-v + 0.5) : std::floor(v + 0.5)); }

struct Expected {
  std::vector<Point3> points;
};

std::vector<Point3> closed_curve(bool lemniscate, double r, double phi_deg, Point3 c, double s) {
  const double length = lemniscate ? 5.24411510858424 * r : 2 * kPi * r;
  const long n = std::max(lemniscate ? 4L : 3L, round_half_away(length / s));
  const double phi = phi_deg * kPi / 180;
  std::vector<Point3> out;
  for (long k = 0; k < n; ++k) {
    const double t = 2 * kPi * k / n;
    double u = r * std::cos(t), v = r * std::sin(t);
    if (lemniscate) {
      const double d = 1 + std::sin(t) * std::sin(t);
      u = r * std::cos(t) / d;
      v = r * std::sin(t) * std::cos(t) / d;
    }
    out.push_back(Point3{float(u + c.x), float(std::cos(phi) * v + c.y), float(std::sin(phi) * v + c.z)});
  }
  return out;
}

void expect_points(const Trajectory& trajectory, const std::vector<Point3>& expected) {
  ASSERT_EQ(trajectory.point_count(), expected.size());
  for (uint32_t k = 0; k < expected.size(); ++k) {
    const Point3 p = trajectory.point(k);
    EXPECT_NEAR(p.x, expected[k].x, kTolMm) << "point " << k;
    EXPECT_NEAR(p.y, expected[k].y, kTolMm) << "point " << k;
    EXPECT_NEAR(p.z, expected[k].z, kTolMm) << "point " << k;
  }
}

TEST(Trajectory, LineIncludesBothEnds) {
  ShapeParams p;
  p.shape = Shape::kLine;
  p.start = {10, -5, 200};
  p.direction = {30, 40, 0};  // length 50 mm, default spacing 4 -> round(12.5) = 13 segments
  Trajectory t;
  ASSERT_EQ(t.set_shape(p), TrajectoryError::kOk);
  std::vector<Point3> expected;
  for (int k = 0; k <= 13; ++k) {
    const double f = k / 13.0;
    expected.push_back(Point3{float(10 + 30 * f), float(-5 + 40 * f), 200});
  }
  expect_points(t, expected);
}

TEST(Trajectory, ShortLineHasAtLeastOneSegment) {
  ShapeParams p;
  p.shape = Shape::kLine;
  p.direction = {0, 0, 1};
  Trajectory t;
  ASSERT_EQ(t.set_shape(p), TrajectoryError::kOk);
  EXPECT_EQ(t.point_count(), 2u);
  EXPECT_NEAR(t.point(1).z, 1.0f, kTolMm);
}

TEST(Trajectory, CircleRotatedAboutX) {
  ShapeParams p;
  p.shape = Shape::kCircle;
  p.centre = {1, 2, 150};
  p.radius = 20;
  p.rotation_x_deg = 30;
  p.spacing = 5;  // 2 pi 20 / 5 = 25.13 -> 25 points
  Trajectory t;
  ASSERT_EQ(t.set_shape(p), TrajectoryError::kOk);
  EXPECT_EQ(t.point_count(), 25u);
  expect_points(t, closed_curve(false, 20, 30, p.centre, 5));
}

TEST(Trajectory, TinyCircleHasThreePoints) {
  ShapeParams p;
  p.shape = Shape::kCircle;
  p.radius = 0.1f;
  Trajectory t;
  ASSERT_EQ(t.set_shape(p), TrajectoryError::kOk);
  EXPECT_EQ(t.point_count(), 3u);
}

TEST(Trajectory, LemniscateFigureEight) {
  ShapeParams p;
  p.shape = Shape::kLemniscate;
  p.centre = {0, 0, 180};
  p.radius = 25;
  p.rotation_x_deg = -15;  // L = 131.1 mm, default spacing -> round(32.78) = 33 points
  Trajectory t;
  ASSERT_EQ(t.set_shape(p), TrajectoryError::kOk);
  EXPECT_EQ(t.point_count(), 33u);
  expect_points(t, closed_curve(true, 25, -15, p.centre, 4));
}

TEST(Trajectory, InvalidParametersLeaveTheTrajectoryUnchanged) {
  Trajectory t;
  ShapeParams good;
  good.shape = Shape::kCircle;
  good.radius = 10;
  ASSERT_EQ(t.set_shape(good), TrajectoryError::kOk);
  const uint32_t count = t.point_count();

  ShapeParams bad = good;
  bad.radius = 0;
  EXPECT_EQ(t.set_shape(bad), TrajectoryError::kBadRadius);
  bad = good;
  bad.centre.x = std::nanf("");
  EXPECT_EQ(t.set_shape(bad), TrajectoryError::kNotFinite);
  bad = good;
  bad.spacing = -1;
  EXPECT_EQ(t.set_shape(bad), TrajectoryError::kBadSpacing);
  bad = good;
  bad.spacing = 1e-6f;
  EXPECT_EQ(t.set_shape(bad), TrajectoryError::kTooManyPoints);
  EXPECT_EQ(t.point_count(), count);
  EXPECT_EQ(t.params().shape, Shape::kCircle);
}

TEST(Trajectory, WaypointsAppendInChunksUpToCapacity) {
  Trajectory t;
  std::vector<Point3> chunk(16);
  for (size_t i = 0; i < chunk.size(); ++i) chunk[i] = Point3{float(i), 0, 0};
  ASSERT_EQ(t.set_waypoints(chunk.data(), chunk.size(), false), TrajectoryError::kOk);
  for (size_t n = 16; n < rig::kMaxWaypoints; n += 16) {
    ASSERT_EQ(t.set_waypoints(chunk.data(), chunk.size(), true), TrajectoryError::kOk);
  }
  EXPECT_EQ(t.point_count(), rig::kMaxWaypoints);
  EXPECT_EQ(t.point(17).x, 1.0f);
  EXPECT_EQ(t.set_waypoints(chunk.data(), 1, true), TrajectoryError::kTooManyPoints);
  EXPECT_EQ(t.point_count(), rig::kMaxWaypoints);
  // Replacing starts a new list.
  ASSERT_EQ(t.set_waypoints(chunk.data() + 3, 2, false), TrajectoryError::kOk);
  EXPECT_EQ(t.point_count(), 2u);
  EXPECT_EQ(t.point(0).x, 3.0f);
}

TEST(Trajectory, WaypointsMustBeFiniteAndNonEmpty) {
  Trajectory t;
  const Point3 bad[2] = {{0, 0, 0}, {0, INFINITY, 0}};
  EXPECT_EQ(t.set_waypoints(bad, 2, false), TrajectoryError::kNotFinite);
  EXPECT_EQ(t.set_waypoints(bad, 0, false), TrajectoryError::kEmpty);
  EXPECT_FALSE(t.loaded());
}

TEST(Trajectory, DigitPointsKeepTheirTargetsAndCommandsAndFollowTheAppendRules) {
  Trajectory t;
  const Point3 targets[3] = {{1, 2, 3}, {4, 5, 6}, {7, 8, 9}};
  const uint8_t digits[9] = {10, 11, 12, 20, 21, 22, 30, 31, 32};
  ASSERT_EQ(t.set_digit_points(targets, digits, 2, 3, false), TrajectoryError::kOk);
  ASSERT_EQ(t.set_digit_points(targets + 2, digits + 6, 1, 3, true), TrajectoryError::kOk);
  EXPECT_EQ(t.kind(), rig::TrajectoryKind::kDigits);
  EXPECT_EQ(t.point_count(), 3u);
  EXPECT_EQ(t.channels(), 3u);
  EXPECT_EQ(t.point(2).y, 8.0f);
  EXPECT_EQ(std::vector<uint8_t>(t.digits(1), t.digits(1) + 3), (std::vector<uint8_t>{20, 21, 22}));
  // Appending waypoints onto digits, or digits of another channel count, starts anew.
  ASSERT_EQ(t.set_digit_points(targets, digits, 1, 2, true), TrajectoryError::kOk);
  EXPECT_EQ(t.point_count(), 1u);
  ASSERT_EQ(t.set_waypoints(targets, 2, true), TrajectoryError::kOk);
  EXPECT_EQ(t.kind(), rig::TrajectoryKind::kTargets);
  EXPECT_EQ(t.point_count(), 2u);
  EXPECT_EQ(t.digits(0), nullptr);
  EXPECT_EQ(t.channels(), 0u);
  // And digits appended onto waypoints start a new digit list too.
  ASSERT_EQ(t.set_digit_points(targets, digits, 1, 3, true), TrajectoryError::kOk);
  EXPECT_EQ(t.point_count(), 1u);
  EXPECT_EQ(t.kind(), rig::TrajectoryKind::kDigits);
}

TEST(Trajectory, DigitPointsAreAllOrNothing) {
  Trajectory t;
  std::vector<Point3> targets(rig::kMaxWaypoints + 1, Point3{1, 1, 1});
  std::vector<uint8_t> digits(3 * targets.size(), 5);
  ASSERT_EQ(t.set_digit_points(targets.data(), digits.data(), 4, 3, false), TrajectoryError::kOk);
  EXPECT_EQ(t.set_digit_points(targets.data(), digits.data(), rig::kMaxWaypoints, 3, true),
            TrajectoryError::kTooManyPoints);
  targets[1].z = NAN;
  EXPECT_EQ(t.set_digit_points(targets.data(), digits.data(), 2, 3, false), TrajectoryError::kNotFinite);
  EXPECT_EQ(t.set_digit_points(targets.data(), digits.data(), 1, 0, false), TrajectoryError::kBadChannels);
  EXPECT_EQ(t.set_digit_points(targets.data(), digits.data(), 1, 9, false), TrajectoryError::kBadChannels);
  EXPECT_EQ(t.set_digit_points(targets.data(), digits.data(), 0, 3, false), TrajectoryError::kEmpty);
  EXPECT_EQ(t.point_count(), 4u);  // every refusal left the list as it was
  EXPECT_EQ(t.point(3).z, 1.0f);
  ASSERT_EQ(t.set_digit_points(targets.data() + 2, digits.data(), rig::kMaxWaypoints, 3, false),
            TrajectoryError::kOk);
  EXPECT_EQ(t.point_count(), rig::kMaxWaypoints);
}

TEST(Player, CommandsEachPointForItsDwellThenFinishes) {
  rig::Player player;
  rig::PlaySettings settings;
  settings.dwell_ms = 100;
  settings.loops = 2;
  EXPECT_EQ(player.play(1000, 3, settings), rig::PlaybackEvent::kCommandPoint);
  EXPECT_EQ(player.index(), 0u);
  std::vector<std::pair<uint32_t, uint32_t>> commanded = {{0, 0}};
  for (uint32_t now = 1001; now <= 1700; ++now) {
    const rig::PlaybackEvent e = player.step(now);
    if (e == rig::PlaybackEvent::kCommandPoint) commanded.push_back({player.loop(), player.index()});
    if (e == rig::PlaybackEvent::kFinished) {
      EXPECT_EQ(now, 1600u);  // 2 loops x 3 points x 100 ms
      break;
    }
  }
  const std::vector<std::pair<uint32_t, uint32_t>> expected = {{0, 0}, {0, 1}, {0, 2},
                                                               {1, 0}, {1, 1}, {1, 2}};
  EXPECT_EQ(commanded, expected);
  EXPECT_EQ(player.state(), rig::PlaybackState::kDone);
}

TEST(Player, EveryLoopStartsWithItsRestBeforePointZero) {
  rig::Player player;
  rig::PlaySettings settings;
  settings.dwell_ms = 100;
  settings.loops = 2;
  settings.rest_ms = 1000;
  EXPECT_EQ(player.play(0, 2, settings), rig::PlaybackEvent::kRest);
  EXPECT_TRUE(player.resting());
  std::vector<std::pair<uint32_t, rig::PlaybackEvent>> events;
  for (uint32_t now = 1; now <= 3000 && player.state() == rig::PlaybackState::kPlaying; ++now) {
    const rig::PlaybackEvent e = player.step(now);
    if (e != rig::PlaybackEvent::kNone) events.push_back({now, e});
  }
  using E = rig::PlaybackEvent;
  const std::vector<std::pair<uint32_t, E>> expected = {
      {1000, E::kCommandPoint}, {1100, E::kCommandPoint}, {1200, E::kRest},
      {2200, E::kCommandPoint}, {2300, E::kCommandPoint}, {2400, E::kFinished}};
  EXPECT_EQ(events, expected);
  EXPECT_FALSE(player.resting());
  EXPECT_EQ(player.loop(), 1u);
}

TEST(Player, APausedRestKeepsItsRemainingTime) {
  rig::Player player;
  rig::PlaySettings settings;
  settings.dwell_ms = 100;
  settings.rest_ms = 500;
  ASSERT_EQ(player.play(0, 1, settings), rig::PlaybackEvent::kRest);
  player.pause(200);
  EXPECT_TRUE(player.resting());
  EXPECT_EQ(player.step(100000), rig::PlaybackEvent::kNone);
  EXPECT_EQ(player.play(100000, 1, settings), rig::PlaybackEvent::kNone);  // resumes the rest
  EXPECT_EQ(player.step(100299), rig::PlaybackEvent::kNone);
  EXPECT_EQ(player.step(100300), rig::PlaybackEvent::kCommandPoint);
  EXPECT_FALSE(player.resting());
  player.stop();
  EXPECT_FALSE(player.resting());
}

TEST(Player, PauseFreezesTheRemainingDwell) {
  rig::Player player;
  rig::PlaySettings settings;
  settings.dwell_ms = 100;
  player.play(0, 2, settings);
  player.pause(60);
  EXPECT_EQ(player.step(5000), rig::PlaybackEvent::kNone);
  EXPECT_EQ(player.play(10000, 2, settings), rig::PlaybackEvent::kNone);  // resume: no re-command
  EXPECT_EQ(player.step(10039), rig::PlaybackEvent::kNone);
  EXPECT_EQ(player.step(10040), rig::PlaybackEvent::kCommandPoint);
  EXPECT_EQ(player.index(), 1u);
}

}  // namespace
