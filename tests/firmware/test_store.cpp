// The stored trajectory in flash (rig/store.hpp, rig/trajectory_record.hpp): what a record
// keeps of each kind, that a corrupt or foreign record is never played, that the two records
// alternate with a wrap-safe sequence, and that a power cut at any page write of a store or a
// clear leaves exactly the previous trajectory or exactly the new one.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "board_fakes.hpp"
#include "rig/crc32.hpp"
#include "rig/store.hpp"
#include "rig/trajectory_record.hpp"

namespace {

using rig::Point3;
using rig::RecordSummary;
using rig::Shape;
using rig::Trajectory;
using rig::TrajectoryKind;

// A digit trajectory of n points on `channels` channels, distinct per point and per seed.
Trajectory digit_trajectory(size_t n, uint8_t channels, int seed) {
  std::vector<Point3> targets;
  std::vector<uint8_t> digits;
  for (size_t k = 0; k < n; ++k) {
    targets.push_back(Point3{float(k) + 0.25f * seed, -float(k) / 3, -185.0f + seed});
    for (uint8_t c = 0; c < channels; ++c) digits.push_back(uint8_t((k * 7 + c * 31 + seed * 13) % 256));
  }
  Trajectory t;
  EXPECT_EQ(t.set_digit_points(targets.data(), digits.data(), n, channels, false), rig::TrajectoryError::kOk);
  return t;
}

rig::StoreOptions learned_options(const char* name, bool boot) {
  rig::StoreOptions o;
  o.boot = boot;
  std::strncpy(o.name, name, sizeof o.name - 1);
  o.learned = true;
  for (size_t i = 0; i < rig::kModelIdSize; ++i) o.learning.model_id[i] = uint8_t(0xA0 + i);
  o.learning.passes = 5;
  o.learning.kept_pass = 4;
  o.learning.error_mean_mm = 1.25f;
  o.learning.error_max_mm = 2.5f;
  return o;
}

rig::PlaySettings settings(uint32_t dwell_ms, uint32_t rest_ms) {
  rig::PlaySettings s;
  s.dwell_ms = dwell_ms;
  s.loops = 1;
  s.rest_ms = rest_ms;
  return s;
}

// Every point of two trajectories equal (targets bit for bit, digits, kind, channels).
void expect_same(const Trajectory& a, const Trajectory& b) {
  ASSERT_EQ(a.kind(), b.kind());
  ASSERT_EQ(a.point_count(), b.point_count());
  ASSERT_EQ(a.channels(), b.channels());
  for (uint32_t k = 0; k < a.point_count(); ++k) {
    const Point3 p = a.point(k), q = b.point(k);
    ASSERT_EQ(p.x, q.x) << "point " << k;
    ASSERT_EQ(p.y, q.y) << "point " << k;
    ASSERT_EQ(p.z, q.z) << "point " << k;
    if (a.kind() == TrajectoryKind::kDigits) {
      ASSERT_EQ(std::memcmp(a.digits(k), b.digits(k), a.channels()), 0) << "point " << k;
    }
  }
}

// What the store holds now, loaded; false when nothing is stored.
bool stored(const rig::Store& store, Trajectory* t, rig::PlaySettings* s, RecordSummary* summary) {
  const uint8_t* record = store.trajectory(summary);
  return record != nullptr && rig::load_record(record, t, s);
}

TEST(Store, ADigitTrajectoryKeepsEveryTargetCommandAndWhatTheLearningRecorded) {
  rig_test::MemoryFlash flash;
  rig::Store store(flash);
  const Trajectory learned = digit_trajectory(rig::kMaxStoredPoints, rig::kMaxChannels, 1);
  ASSERT_TRUE(store.save_trajectory(learned, settings(5000, 60000), learned_options("fig8", true)));
  EXPECT_EQ(flash.writes, int(rig::kTrajectoryRecordPages));  // 256 points x 20 bytes: all 21 pages

  Trajectory t;
  rig::PlaySettings s;
  RecordSummary summary;
  ASSERT_TRUE(stored(store, &t, &s, &summary));
  expect_same(t, learned);
  EXPECT_EQ(summary.kind, TrajectoryKind::kDigits);
  EXPECT_EQ(summary.point_count, rig::kMaxStoredPoints);
  EXPECT_EQ(summary.channels, rig::kMaxChannels);
  EXPECT_EQ(s.dwell_ms, 5000u);
  EXPECT_EQ(s.rest_ms, 60000u);
  EXPECT_TRUE(s.standalone);  // a stored trajectory always plays standalone
  EXPECT_TRUE(summary.options.boot);
  EXPECT_STREQ(summary.options.name, "fig8");
  ASSERT_TRUE(summary.options.learned);
  EXPECT_EQ(summary.options.learning.model_id[15], 0xAF);
  EXPECT_EQ(summary.options.learning.passes, 5u);
  EXPECT_EQ(summary.options.learning.kept_pass, 4u);
  EXPECT_EQ(summary.options.learning.error_mean_mm, 1.25f);
  EXPECT_EQ(summary.options.learning.error_max_mm, 2.5f);
}

TEST(Store, ShapesAndWaypointsRoundTripWithTheirSettings) {
  rig_test::MemoryFlash flash;
  rig::Store store(flash);
  Trajectory circle;
  rig::ShapeParams p;
  p.shape = Shape::kCircle;
  p.radius = 12;
  p.centre = {1, 2, 3};
  p.rotation_x_deg = 45;
  ASSERT_EQ(circle.set_shape(p), rig::TrajectoryError::kOk);
  rig::PlaySettings looped = settings(1234, 0);
  looped.loops = 3;
  ASSERT_TRUE(store.save_trajectory(circle, looped, rig::StoreOptions{}));
  EXPECT_EQ(flash.writes, 1);  // a shape is its header page alone
  Trajectory t;
  rig::PlaySettings s;
  RecordSummary summary;
  ASSERT_TRUE(stored(store, &t, &s, &summary));
  EXPECT_EQ(summary.shape, Shape::kCircle);
  EXPECT_EQ(summary.point_count, circle.point_count());
  EXPECT_EQ(t.point(5).y, circle.point(5).y);
  EXPECT_EQ(s.loops, 3u);
  EXPECT_FALSE(summary.options.boot);
  EXPECT_FALSE(summary.options.learned);

  Trajectory list;
  std::vector<Point3> points(rig::kMaxWaypoints, Point3{7, 8, 9});
  points[255].z = -1;
  ASSERT_EQ(list.set_waypoints(points.data(), points.size(), false), rig::TrajectoryError::kOk);
  ASSERT_TRUE(store.save_trajectory(list, settings(100, 0), rig::StoreOptions{}));
  ASSERT_TRUE(stored(store, &t, &s, &summary));
  expect_same(t, list);
  EXPECT_EQ(summary.kind, TrajectoryKind::kTargets);
  EXPECT_EQ(summary.shape, Shape::kWaypoints);
}

TEST(Store, ACorruptRecordIsNeverPlayedAndTheOlderValidOneCounts) {
  rig_test::MemoryFlash flash;
  rig::Store store(flash);
  const Trajectory first = digit_trajectory(40, 3, 1), second = digit_trajectory(50, 3, 2);
  ASSERT_TRUE(store.save_trajectory(first, settings(100, 0), rig::StoreOptions{}));
  ASSERT_TRUE(store.save_trajectory(second, settings(100, 0), rig::StoreOptions{}));
  Trajectory t;
  rig::PlaySettings s;
  RecordSummary summary;
  ASSERT_TRUE(stored(store, &t, &s, &summary));
  expect_same(t, second);
  // One bit of the newer record's data flipped: its data CRC fails, the older one counts.
  const size_t second_record = rig::kTrajectoryFirstPage + rig::kTrajectoryRecordPages;
  flash.bytes[(second_record + 1) * rig::kFlashPageSize + 100] ^= 0x04;
  ASSERT_TRUE(stored(store, &t, &s, &summary));
  expect_same(t, first);
  // A header byte of the older one too: nothing is stored.
  flash.bytes[rig::kTrajectoryFirstPage * rig::kFlashPageSize + 24] ^= 0x01;
  EXPECT_EQ(store.trajectory(), nullptr);
}

TEST(Store, ARecordWithAFieldOutsideItsBoundsIsInvalidEvenWithValidCrcs) {
  rig_test::MemoryFlash flash;
  rig::Store store(flash);
  ASSERT_TRUE(store.save_trajectory(digit_trajectory(3, 3, 1), settings(100, 0), rig::StoreOptions{}));
  uint8_t* header = flash.bytes.data();
  const auto reseal = [&] {  // the header CRC of bytes 0..251, so only the bound can fail
    const uint32_t crc = rig::crc32(header, 252);
    std::memcpy(header + 252, &crc, 4);
  };
  ASSERT_NE(store.trajectory(), nullptr);
  const std::vector<uint8_t> good(header, header + rig::kFlashPageSize);
  const std::vector<std::pair<size_t, uint8_t>> bad = {
      {10, 2},     // kind
      {11, 0x02},  // an unknown flag
      {13, 0},     // a digit trajectory without channels
      {13, 9},     // more channels than the board has outputs
      {24, 0},     // dwell 0 (with bytes 25..27 zero)
      {84, 0x07},  // a control character in the name
      {100, 2},    // the learned flag
      {200, 1},    // the reserved zeros
  };
  for (const auto& [at, value] : bad) {
    std::memcpy(header, good.data(), good.size());
    header[at] = value;
    if (at == 24) std::memset(header + 25, 0, 3);
    reseal();
    EXPECT_EQ(store.trajectory(), nullptr) << "byte " << at << " = " << int(value);
  }
  std::memcpy(header, good.data(), good.size());
  EXPECT_NE(store.trajectory(), nullptr);
}

TEST(Store, TheRecordsAlternateAndTheSequenceComparesAcrossItsWrap) {
  rig_test::MemoryFlash flash;
  rig::Store store(flash);
  const Trajectory a = digit_trajectory(5, 3, 1), b = digit_trajectory(6, 3, 2);
  ASSERT_TRUE(store.save_trajectory(a, settings(100, 0), rig::StoreOptions{}));
  ASSERT_TRUE(store.save_trajectory(b, settings(100, 0), rig::StoreOptions{}));
  // Give record 0 (a) the sequence 0xFFFFFFFF and record 1 (b) the sequence 0, resealed.
  const auto set_sequence = [&](size_t record, uint32_t sequence) {
    uint8_t* header = flash.bytes.data() + record * rig::kTrajectoryRecordPages * rig::kFlashPageSize;
    std::memcpy(header + 4, &sequence, 4);
    const uint32_t crc = rig::crc32(header, 252);
    std::memcpy(header + 252, &crc, 4);
  };
  set_sequence(0, 0xFFFFFFFFu);
  set_sequence(1, 0);
  Trajectory t;
  rig::PlaySettings s;
  RecordSummary summary;
  ASSERT_TRUE(stored(store, &t, &s, &summary));
  expect_same(t, b);  // 0 follows 0xFFFFFFFF
  // The next write goes over a (the older), with sequence 1.
  const Trajectory c = digit_trajectory(7, 3, 3);
  ASSERT_TRUE(store.save_trajectory(c, settings(100, 0), rig::StoreOptions{}));
  ASSERT_TRUE(stored(store, &t, &s, &summary));
  expect_same(t, c);
  uint32_t sequence = 0;
  std::memcpy(&sequence, flash.bytes.data() + 4, 4);
  EXPECT_EQ(sequence, 1u);
}

TEST(Store, AProtocolOneBootTrajectoryIsNotTakenForAStoredOne) {
  rig_test::MemoryFlash flash;
  const uint8_t old_header[12] = {'R', 'G', 'T', 'B', 60, 0, 0, 0, 0x12, 0x34, 0, 0};
  std::memcpy(flash.bytes.data(), old_header, sizeof old_header);
  const uint8_t old_blob[4] = {'R', 'G', 'T', '1'};
  std::memcpy(flash.bytes.data() + 12, old_blob, sizeof old_blob);
  rig::Store store(flash);
  EXPECT_EQ(store.trajectory(), nullptr);
  // And the first store after it goes in cleanly.
  ASSERT_TRUE(store.save_trajectory(digit_trajectory(5, 3, 1), settings(100, 0), rig::StoreOptions{}));
  EXPECT_NE(store.trajectory(), nullptr);
}

// The heart of the two records: a power cut at the k-th page write of a store, for every k,
// the cut page left half programmed; then a fresh board reads the store.
TEST(Store, APowerCutAtAnyPageWriteOfAStoreLeavesThePreviousTrajectoryOrTheNewOne) {
  const Trajectory previous = digit_trajectory(100, 3, 1);
  const Trajectory next = digit_trajectory(rig::kMaxStoredPoints, 3, 2);
  for (bool second_store : {false, true}) {  // into record 1, then (over an older one) record 0
    rig_test::MemoryFlash reference;
    {
      rig::Store store(reference);
      if (second_store) {
        ASSERT_TRUE(store.save_trajectory(digit_trajectory(9, 3, 9), settings(100, 0), rig::StoreOptions{}));
      }
      ASSERT_TRUE(store.save_trajectory(previous, settings(100, 0), learned_options("previous", true)));
    }
    const int writes = 1 + int((next.point_count() * 15 + 255) / 256);  // header + 15 data pages
    for (int k = 0; k <= writes; ++k) {
      rig_test::MemoryFlash flash = reference;
      flash.fail_after = k;
      flash.tear = true;
      rig::Store store(flash);
      const bool saved = store.save_trajectory(next, settings(200, 0), learned_options("next", false));
      EXPECT_EQ(saved, k >= writes) << "cut at write " << k;
      flash.fail_after = -1;
      rig::Store after_reset(flash);  // power comes back
      Trajectory t;
      rig::PlaySettings s;
      RecordSummary summary;
      ASSERT_TRUE(stored(after_reset, &t, &s, &summary)) << "cut at write " << k << ": nothing stored";
      if (k >= writes) {
        expect_same(t, next);
        EXPECT_STREQ(summary.options.name, "next");
        EXPECT_FALSE(summary.options.boot);
      } else {
        expect_same(t, previous);
        EXPECT_STREQ(summary.options.name, "previous");
        EXPECT_TRUE(summary.options.boot);
        EXPECT_EQ(s.dwell_ms, 100u);
      }
    }
  }
}

TEST(Store, APowerCutWhileClearingLeavesTheTrajectoryOrNothingNeverAnOlderOne) {
  rig_test::MemoryFlash reference;
  {
    rig::Store store(reference);
    ASSERT_TRUE(store.save_trajectory(digit_trajectory(10, 3, 1), settings(100, 0), rig::StoreOptions{}));
    ASSERT_TRUE(store.save_trajectory(digit_trajectory(20, 3, 2), settings(100, 0), rig::StoreOptions{}));
  }
  for (int k = 0; k <= 1; ++k) {
    rig_test::MemoryFlash flash = reference;
    flash.fail_after = k;
    flash.tear = true;
    rig::Store store(flash);
    EXPECT_EQ(store.clear_trajectory(), k == 1);
    flash.fail_after = -1;
    rig::Store after_reset(flash);
    RecordSummary summary;
    const uint8_t* record = after_reset.trajectory(&summary);
    if (k == 1) {
      EXPECT_EQ(record, nullptr);  // cleared: the older record (10 points) does not come back
    } else {
      ASSERT_NE(record, nullptr);
      EXPECT_EQ(summary.point_count, 20u);
    }
  }
  // Clearing when nothing is stored writes nothing; storing after a clear works.
  rig_test::MemoryFlash flash = reference;
  rig::Store store(flash);
  ASSERT_TRUE(store.clear_trajectory());
  const int writes = flash.writes;
  ASSERT_TRUE(store.clear_trajectory());
  EXPECT_EQ(flash.writes, writes);
  ASSERT_TRUE(store.save_trajectory(digit_trajectory(30, 3, 3), settings(100, 0), rig::StoreOptions{}));
  RecordSummary summary;
  ASSERT_NE(store.trajectory(&summary), nullptr);
  EXPECT_EQ(summary.point_count, 30u);
}

TEST(Store, WithoutTheRegionNothingIsStored) {
  rig_test::MemoryFlash small(rig::kStorePages - 1);
  rig::Store store(small);
  EXPECT_FALSE(store.save_trajectory(digit_trajectory(3, 3, 1), settings(100, 0), rig::StoreOptions{}));
  EXPECT_FALSE(store.clear_trajectory());
  EXPECT_EQ(store.trajectory(), nullptr);
  EXPECT_EQ(small.writes, 0);
}

TEST(StoredName, OnlyPrintableAsciiUpToFifteenCharacters) {
  EXPECT_TRUE(rig::valid_stored_name("", 16));
  EXPECT_TRUE(rig::valid_stored_name("fig-8 learned~!", 16));  // 15 characters
  EXPECT_FALSE(rig::valid_stored_name("sixteen chars!!!", 16));  // no NUL within 16 bytes
  EXPECT_FALSE(rig::valid_stored_name("tab\there", 16));
  EXPECT_FALSE(rig::valid_stored_name("caf\xc3\xa9", 16));  // UTF-8 beyond ASCII
}

}  // namespace
