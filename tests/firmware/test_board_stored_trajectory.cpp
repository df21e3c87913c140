// The stored trajectory through the protocol (proto/README.md, "The stored trajectory"): digit
// trajectories loaded in chunks and played without a model, clamped to the limits of now;
// StoreTrajectory with its flags and what the learning recorded; PlayStored from point 0 after
// the stored rest; the refusal to replace a learned trajectory by accident; e-stop, faults and
// link loss during a stored playback; a power cut at every page write of a store; Info and
// Status. The board runs the identity model (a target (a, b, c) asks for digits (a, b, c)) or
// none, so every expected digit is plain arithmetic.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "board_fakes.hpp"
#include "model_image_builder.hpp"
#include "rig/board.hpp"

namespace {

using rig_test::FakePorts;
using Digits = std::vector<uint8_t>;

struct DigitLoad {
  std::vector<rig_Vec3> targets;
  std::vector<Digits> digits;
  bool append = false;
  uint32_t dwell_ms = 100;
  uint32_t rest_ms = 0;
  uint32_t loops = 0;
  bool standalone = false;
};

struct Store {
  bool boot = false;
  bool replace = false;
  std::string name;
  bool learned = false;
  uint32_t passes = 0;
  uint32_t kept_pass = 0;
  float error_mean_mm = 0;
  float error_max_mm = 0;
  size_t model_id_size = 16;
};

class StoredTrajectoryTest : public ::testing::Test {
 protected:
  void SetUp() override { start(); }

  // A new board over the same ports (a reset), with the identity model or with none.
  void start(bool with_model = true, uint8_t channels = rig::kDefaultChannelCount) {
    static const std::vector<uint8_t> identity = rig_test::build_image(rig_test::identity_spec());
    rig::BoardConfig config;
    config.dac.channel_count = channels;
    board = std::make_unique<rig::Board>(
        p.ports(), with_model ? rig::ModelImage{identity.data(), identity.size()} : rig::ModelImage{nullptr, 0},
        config);
    board->begin();
  }

  std::vector<rig_BoardMessage> exchange(const std::vector<uint8_t>& bytes) {
    p.link.output.clear();
    p.link.send(bytes);
    for (int i = 0; i < 100 && !p.link.input.empty(); ++i) board->poll();
    board->poll();
    return rig_test::decode_messages(p.link.output);
  }
  // The response to a request; the messages that came with it (telemetry) in `sent`.
  rig_Response call(rig_Request request, std::vector<rig_BoardMessage>* sent = nullptr) {
    request.seq = ++seq;
    const auto messages = exchange(rig_test::request_frame(request));
    if (sent != nullptr) *sent = messages;
    for (const auto& m : messages) {
      if (m.which_kind == rig_BoardMessage_response_tag) return m.kind.response;
    }
    ADD_FAILURE() << "no response";
    return rig_Response{};
  }
  rig_Response simple(pb_size_t body, std::vector<rig_BoardMessage>* sent = nullptr) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = body;
    return call(r, sent);
  }
  rig_Status status() { return simple(rig_Request_get_status_tag).body.status; }
  rig_Response set_digits_all(uint32_t digit) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_set_digits_tag;
    r.body.set_digits.digits_count = 3;
    for (int c = 0; c < 3; ++c) r.body.set_digits.digits[c] = digit;
    return call(r);
  }
  rig_Info info() { return simple(rig_Request_get_info_tag).body.info; }

  rig_Response load_digits(const DigitLoad& load) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_load_digit_points_tag;
    rig_LoadDigitPoints& d = r.body.load_digit_points;
    d.points_count = static_cast<pb_size_t>(load.targets.size());
    for (size_t i = 0; i < load.targets.size(); ++i) {
      d.points[i].has_target = true;
      d.points[i].target = load.targets[i];
      d.points[i].digits.size = static_cast<pb_size_t>(load.digits[i].size());
      std::memcpy(d.points[i].digits.bytes, load.digits[i].data(), load.digits[i].size());
    }
    d.append = load.append;
    d.dwell_ms = load.dwell_ms;
    d.rest_ms = load.rest_ms;
    d.loops = load.loops;
    d.standalone = load.standalone;
    return call(r);
  }
  // n points in chunks of 12: targets (k, -k, -185), digits (k % 50, 10 + k % 50, 20 + k % 50).
  rig_Response load_digit_list(size_t n, uint32_t dwell_ms = 100, uint32_t rest_ms = 0, int offset = 0) {
    rig_Response last{};
    for (size_t first = 0; first < n; first += 12) {
      DigitLoad load;
      for (size_t k = first; k < n && k < first + 12; ++k) {
        load.targets.push_back(rig_Vec3{float(k), -float(k), -185});
        load.digits.push_back(command(k, offset));
      }
      load.append = first > 0;
      load.dwell_ms = dwell_ms;
      load.rest_ms = rest_ms;
      last = load_digits(load);
      if (last.error != rig_ErrorCode_OK) return last;
    }
    return last;
  }
  static Digits command(size_t k, int offset = 0) {
    const uint8_t d = uint8_t((k + offset) % 50);
    return {d, uint8_t(10 + d), uint8_t(20 + d)};
  }
  rig_Response store(const Store& s) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_store_trajectory_tag;
    rig_StoreTrajectory& t = r.body.store_trajectory;
    t.boot = s.boot;
    t.replace = s.replace;
    std::strncpy(t.name, s.name.c_str(), sizeof t.name - 1);
    if (s.learned) {
      t.has_learned = true;
      t.learned.model_id.size = static_cast<pb_size_t>(s.model_id_size);
      for (size_t i = 0; i < s.model_id_size; ++i) t.learned.model_id.bytes[i] = uint8_t(i + 1);
      t.learned.passes = s.passes;
      t.learned.kept_pass = s.kept_pass;
      t.learned.error_mean_mm = s.error_mean_mm;
      t.learned.error_max_mm = s.error_max_mm;
    }
    return call(r);
  }
  static Store learned(const char* name, bool boot = false) {
    Store s;
    s.boot = boot;
    s.name = name;
    s.learned = true;
    s.passes = 5;
    s.kept_pass = 3;
    s.error_mean_mm = 1.2f;
    s.error_max_mm = 2.4f;
    return s;
  }

  // Advances the clock 1 ms per poll; returns what the board sent meanwhile.
  std::vector<rig_BoardMessage> run_for(uint32_t ms) {
    p.link.output.clear();
    for (uint32_t i = 0; i < ms; ++i) {
      p.clock.now += 1;
      board->poll();
    }
    return rig_test::decode_messages(p.link.output);
  }
  static std::vector<rig_PointReached> reached(const std::vector<rig_BoardMessage>& messages) {
    std::vector<rig_PointReached> out;
    for (const auto& m : messages) {
      if (m.which_kind == rig_BoardMessage_telemetry_tag &&
          m.kind.telemetry.which_event == rig_Telemetry_point_reached_tag) {
        out.push_back(m.kind.telemetry.event.point_reached);
      }
    }
    return out;
  }
  static std::vector<int> digits_of(const rig_PointReached& r) {
    return std::vector<int>(r.digits, r.digits + r.digits_count);
  }
  std::vector<int> first3() const {
    const auto o = p.dac.outputs();
    return {o[0], o[1], o[2]};
  }

  FakePorts p;
  std::unique_ptr<rig::Board> board;
  uint32_t seq = 0;
};

TEST_F(StoredTrajectoryTest, ADigitTrajectoryPlaysItsCommandsAsTheyAreWithoutAModel) {
  start(false);  // no model at all: a digit trajectory needs none
  ASSERT_EQ(load_digit_list(30, 50).error, rig_ErrorCode_OK);  // 1.5 s: within the link timeout
  rig_Status s = status();
  EXPECT_EQ(s.point_count, 30u);
  EXPECT_EQ(s.trajectory_kind, rig_TrajectoryKind_TRAJECTORY_KIND_DIGITS);
  EXPECT_FALSE(s.from_store);
  std::vector<rig_BoardMessage> sent;
  ASSERT_EQ(simple(rig_Request_play_tag, &sent).error, rig_ErrorCode_OK);
  std::vector<rig_PointReached> points = reached(sent);
  const auto later = reached(run_for(30 * 50));
  points.insert(points.end(), later.begin(), later.end());
  ASSERT_EQ(points.size(), 30u);
  for (size_t k = 0; k < points.size(); ++k) {
    EXPECT_EQ(points[k].index, k);
    const Digits c = command(k);
    EXPECT_EQ(digits_of(points[k]), (std::vector<int>{c[0], c[1], c[2]})) << "point " << k;
    EXPECT_FALSE(points[k].clamped);
    EXPECT_EQ(points[k].cluster, 0u);
    EXPECT_TRUE(std::isnan(points[k].predicted_error_mm));  // no model, no prediction
    EXPECT_EQ(points[k].target.x, float(k));
    EXPECT_EQ(points[k].target.y, -float(k));
  }
  EXPECT_EQ(status().playback, rig_PlaybackState_PLAYBACK_DONE);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));  // vented at the end
}

TEST_F(StoredTrajectoryTest, ADigitPointAboveTheLimitsOfNowIsClampedAndFlagged) {
  DigitLoad load;
  load.targets = {{1, 1, 1}, {2, 2, 2}};
  load.digits = {{200, 30, 82}, {83, 10, 255}};
  ASSERT_EQ(load_digits(load).error, rig_ErrorCode_OK);  // 0..255 loads: the limits may change
  std::vector<rig_BoardMessage> sent;
  ASSERT_EQ(simple(rig_Request_play_tag, &sent).error, rig_ErrorCode_OK);
  auto points = reached(sent);
  ASSERT_EQ(points.size(), 1u);
  EXPECT_EQ(digits_of(points[0]), (std::vector<int>{82, 30, 82}));  // the default limit 82
  EXPECT_TRUE(points[0].clamped);
  // Limits lowered during the playback apply to the next point.
  rig_Request limits = rig_Request_init_zero;
  limits.which_body = rig_Request_set_limits_tag;
  limits.body.set_limits.max_digit_count = 3;
  limits.body.set_limits.max_digit[0] = 117;
  limits.body.set_limits.max_digit[1] = 5;
  limits.body.set_limits.max_digit[2] = 117;
  ASSERT_EQ(call(limits).error, rig_ErrorCode_OK);
  EXPECT_EQ(first3(), (std::vector<int>{82, 5, 82}));
  points = reached(run_for(100));
  ASSERT_EQ(points.size(), 1u);
  EXPECT_EQ(digits_of(points[0]), (std::vector<int>{83, 5, 117}));
  EXPECT_TRUE(points[0].clamped);
}

TEST_F(StoredTrajectoryTest, LoadDigitPointsRefusesWhatItCannotPlayAndChangesNothing) {
  ASSERT_EQ(load_digit_list(20).error, rig_ErrorCode_OK);
  const auto refused = [&](DigitLoad load) {
    EXPECT_EQ(load_digits(load).error, rig_ErrorCode_ERR_INVALID);
    EXPECT_EQ(status().point_count, 20u);
  };
  DigitLoad two_digits;
  two_digits.targets = {{1, 1, 1}};
  two_digits.digits = {{1, 2}};
  refused(two_digits);  // one digit per channel: exactly 3
  DigitLoad empty;
  empty.append = true;
  refused(empty);
  DigitLoad not_finite;
  not_finite.targets = {{1, NAN, 1}};
  not_finite.digits = {{1, 2, 3}};
  refused(not_finite);
  DigitLoad long_dwell = not_finite;
  long_dwell.targets = {{1, 1, 1}};
  long_dwell.dwell_ms = rig::kMaxDwellMs + 1;
  refused(long_dwell);
  DigitLoad long_rest = long_dwell;
  long_rest.dwell_ms = 100;
  long_rest.rest_ms = rig::kMaxRestMs + 1;
  refused(long_rest);
  // The capacity: 256 points in all; a chunk that would pass it is refused whole.
  ASSERT_EQ(load_digit_list(rig::kMaxStoredPoints).error, rig_ErrorCode_OK);
  DigitLoad one_more;
  one_more.targets = {{1, 1, 1}};
  one_more.digits = {{1, 2, 3}};
  one_more.append = true;
  EXPECT_EQ(load_digits(one_more).error, rig_ErrorCode_ERR_INVALID);
  EXPECT_EQ(status().point_count, rig::kMaxStoredPoints);
  // Busy while playing.
  ASSERT_EQ(simple(rig_Request_play_tag).error, rig_ErrorCode_OK);
  one_more.append = false;
  EXPECT_EQ(load_digits(one_more).error, rig_ErrorCode_ERR_BUSY);
}

TEST_F(StoredTrajectoryTest, ALearnedTrajectoryIsStoredWithWhatTheLearningRecordedAndPlaysOnRequest) {
  ASSERT_EQ(load_digit_list(40, 200, 500).error, rig_ErrorCode_OK);
  const rig_Response stored = store(learned("fig8 learned"));
  ASSERT_EQ(stored.error, rig_ErrorCode_OK);
  ASSERT_EQ(stored.which_body, rig_Response_info_tag);
  const rig_StoredTrajectory& b = stored.body.info.boot_trajectory;
  ASSERT_TRUE(stored.body.info.has_boot_trajectory);
  EXPECT_TRUE(b.stored);
  EXPECT_FALSE(b.present);  // stored, not marked for power-up
  EXPECT_EQ(b.kind, rig_TrajectoryKind_TRAJECTORY_KIND_DIGITS);
  EXPECT_EQ(b.point_count, 40u);
  EXPECT_EQ(b.dwell_ms, 200u);
  EXPECT_EQ(b.rest_ms, 500u);
  EXPECT_EQ(b.loops, 1u);
  EXPECT_STREQ(b.name, "fig8 learned");
  ASSERT_TRUE(b.has_learned);
  EXPECT_EQ(b.learned.model_id.size, 16);
  EXPECT_EQ(b.learned.model_id.bytes[15], 16);
  EXPECT_EQ(b.learned.passes, 5u);
  EXPECT_EQ(b.learned.kept_pass, 3u);
  EXPECT_EQ(b.learned.error_mean_mm, 1.2f);
  EXPECT_EQ(b.learned.error_max_mm, 2.4f);
  EXPECT_EQ(stored.body.info.stored_capacity, rig::kMaxStoredPoints);
  EXPECT_TRUE(status().from_store);

  // After a reset it is kept, but not played (and not loaded): only PlayStored plays it.
  p.clock.now = 0;
  start();
  EXPECT_EQ(status().point_count, 0u);
  EXPECT_TRUE(info().boot_trajectory.stored);
  ASSERT_EQ(simple(rig_Request_set_digits_tag).error, rig_ErrorCode_OK);
  std::vector<rig_BoardMessage> sent;
  const rig_Response play = simple(rig_Request_play_stored_tag, &sent);
  ASSERT_EQ(play.error, rig_ErrorCode_OK);
  EXPECT_EQ(play.body.status.point_count, 40u);
  EXPECT_TRUE(play.body.status.resting);
  EXPECT_TRUE(play.body.status.standalone);
  EXPECT_TRUE(play.body.status.from_store);
  EXPECT_TRUE(reached(sent).empty());  // its 500 ms rest first, vented
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
  EXPECT_TRUE(reached(run_for(499)).empty());
  const auto first = reached(run_for(1));
  ASSERT_EQ(first.size(), 1u);
  EXPECT_EQ(first[0].index, 0u);
  EXPECT_EQ(first3(), (std::vector<int>{0, 10, 20}));
  EXPECT_FALSE(status().resting);
}

TEST_F(StoredTrajectoryTest, ABootTrajectoryRestsVentedAtPowerUpThenPlaysWithNoHost) {
  ASSERT_EQ(load_digit_list(3, 1000, 2000).error, rig_ErrorCode_OK);
  ASSERT_EQ(store(learned("boot", true)).error, rig_ErrorCode_OK);
  EXPECT_TRUE(info().boot_trajectory.present);
  p.clock.now = 0;
  p.dac.events.clear();
  start();
  EXPECT_EQ(board->player().state(), rig::PlaybackState::kPlaying);
  EXPECT_TRUE(board->player().resting());
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
  for (uint32_t t = 0; t < 6000; t += 10) {  // no host ever speaks: standalone
    p.clock.now += 10;
    board->poll();
    if (p.clock.now == 1990) {
      EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
    } else if (p.clock.now == 2500) {
      EXPECT_EQ(first3(), (std::vector<int>{0, 10, 20}));
    } else if (p.clock.now == 4500) {
      EXPECT_EQ(first3(), (std::vector<int>{2, 12, 22}));
    }
  }
  EXPECT_EQ(board->player().state(), rig::PlaybackState::kDone);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
}

TEST_F(StoredTrajectoryTest, PlayStoredIsRefusedWhileAPlaybackRunsAndStartsFromPointZeroAfterStop) {
  ASSERT_EQ(load_digit_list(10, 100).error, rig_ErrorCode_OK);
  ASSERT_EQ(store(learned("boot", true)).error, rig_ErrorCode_OK);
  start();  // plays from power-up
  run_for(450);
  EXPECT_EQ(status().point_index, 4u);
  EXPECT_EQ(simple(rig_Request_play_stored_tag).error, rig_ErrorCode_ERR_BUSY);
  EXPECT_EQ(status().point_index, 4u);  // untouched
  simple(rig_Request_pause_tag);
  EXPECT_EQ(simple(rig_Request_play_stored_tag).error, rig_ErrorCode_ERR_BUSY);
  ASSERT_EQ(simple(rig_Request_stop_tag).error, rig_ErrorCode_OK);
  std::vector<rig_BoardMessage> sent;
  ASSERT_EQ(simple(rig_Request_play_stored_tag, &sent).error, rig_ErrorCode_OK);
  const auto points = reached(sent);
  ASSERT_EQ(points.size(), 1u);
  EXPECT_EQ(points[0].index, 0u);
  EXPECT_EQ(points[0].loop, 0u);
}

TEST_F(StoredTrajectoryTest, ALearnedTrajectoryIsReplacedOnlyWhenTheRequestSaysSo) {
  ASSERT_EQ(load_digit_list(5).error, rig_ErrorCode_OK);
  ASSERT_EQ(store(learned("learned")).error, rig_ErrorCode_OK);
  // A plain trajectory over it: refused, the store untouched, the load still in RAM.
  rig_Request plain = rig_Request_init_zero;
  plain.which_body = rig_Request_load_trajectory_tag;
  plain.body.load_trajectory.shape = rig_TrajectoryShape_TRAJECTORY_CIRCLE;
  plain.body.load_trajectory.radius = 10;
  ASSERT_EQ(call(plain).error, rig_ErrorCode_OK);
  const int writes = p.flash.writes;
  EXPECT_EQ(store(Store{}).error, rig_ErrorCode_ERR_STORE_OCCUPIED);
  plain.body.load_trajectory.start_at_boot = true;  // protocol 1's way: refused before it loads
  plain.body.load_trajectory.radius = 20;
  EXPECT_EQ(call(plain).error, rig_ErrorCode_ERR_STORE_OCCUPIED);
  EXPECT_EQ(status().point_count, 16u);  // still the circle of radius 10
  EXPECT_EQ(p.flash.writes, writes);
  EXPECT_STREQ(info().boot_trajectory.name, "learned");
  // Another learned one is refused too, unless it says replace.
  ASSERT_EQ(load_digit_list(6).error, rig_ErrorCode_OK);
  EXPECT_EQ(store(learned("again")).error, rig_ErrorCode_ERR_STORE_OCCUPIED);
  Store replace = learned("again");
  replace.replace = true;
  ASSERT_EQ(store(replace).error, rig_ErrorCode_OK);
  EXPECT_EQ(info().boot_trajectory.point_count, 6u);
  // A plain trajectory is replaced without asking; clear removes any kind.
  ASSERT_EQ(simple(rig_Request_clear_boot_trajectory_tag).error, rig_ErrorCode_OK);
  EXPECT_FALSE(info().has_boot_trajectory);
  EXPECT_FALSE(status().from_store);
  plain.body.load_trajectory.start_at_boot = false;
  ASSERT_EQ(call(plain).error, rig_ErrorCode_OK);
  ASSERT_EQ(store(Store{}).error, rig_ErrorCode_OK);
  ASSERT_EQ(load_digit_list(7).error, rig_ErrorCode_OK);
  ASSERT_EQ(store(learned("over plain")).error, rig_ErrorCode_OK);
  EXPECT_EQ(info().boot_trajectory.kind, rig_TrajectoryKind_TRAJECTORY_KIND_DIGITS);
}

TEST_F(StoredTrajectoryTest, StoreTrajectoryChecksItsArgumentsThenTheBoard) {
  ASSERT_EQ(load_digit_list(5).error, rig_ErrorCode_OK);
  const int writes = p.flash.writes;
  Store bad = learned("x");
  bad.name = "tab\there";
  EXPECT_EQ(store(bad).error, rig_ErrorCode_ERR_INVALID);
  bad = learned("x");
  bad.kept_pass = 6;  // of 5
  EXPECT_EQ(store(bad).error, rig_ErrorCode_ERR_INVALID);
  bad.kept_pass = 0;
  EXPECT_EQ(store(bad).error, rig_ErrorCode_ERR_INVALID);
  bad = learned("x");
  bad.model_id_size = 5;
  EXPECT_EQ(store(bad).error, rig_ErrorCode_ERR_INVALID);
  bad = learned("x");
  bad.error_mean_mm = NAN;
  EXPECT_EQ(store(bad).error, rig_ErrorCode_ERR_INVALID);
  bad = learned("x");
  bad.error_max_mm = 1.0f;  // below the mean 1.2
  EXPECT_EQ(store(bad).error, rig_ErrorCode_ERR_INVALID);
  EXPECT_EQ(p.flash.writes, writes);
  EXPECT_FALSE(info().has_boot_trajectory);

  Store unlearned;  // no model id: learned elsewhere, or not learned at all
  unlearned.learned = true;
  unlearned.model_id_size = 0;
  ASSERT_EQ(store(unlearned).error, rig_ErrorCode_OK);
  EXPECT_EQ(info().boot_trajectory.learned.model_id.size, 0);

  ASSERT_EQ(simple(rig_Request_play_tag).error, rig_ErrorCode_OK);
  EXPECT_EQ(store(Store{}).error, rig_ErrorCode_ERR_BUSY);
  simple(rig_Request_stop_tag);

  // A store write that fails: ERR_STORAGE, the previous trajectory stays stored.
  ASSERT_EQ(load_digit_list(9).error, rig_ErrorCode_OK);
  p.flash.fail_after = 0;
  Store replace;
  replace.replace = true;
  EXPECT_EQ(store(replace).error, rig_ErrorCode_ERR_STORAGE);
  p.flash.fail_after = -1;
  EXPECT_EQ(info().boot_trajectory.point_count, 5u);
  EXPECT_FALSE(status().from_store);

  // Nothing loaded; no persistent storage.
  start();
  EXPECT_EQ(store(Store{}).error, rig_ErrorCode_ERR_NO_TRAJECTORY);
  p.flash.keeps_pages = false;
  start();
  ASSERT_EQ(load_digit_list(5).error, rig_ErrorCode_OK);
  EXPECT_EQ(store(Store{}).error, rig_ErrorCode_ERR_STORAGE);
  EXPECT_EQ(info().stored_capacity, 0u);
}

TEST_F(StoredTrajectoryTest, PlayStoredNeedsAStoredTrajectoryItCanCommand) {
  EXPECT_EQ(simple(rig_Request_play_stored_tag).error, rig_ErrorCode_ERR_NO_TRAJECTORY);
  // A stored target trajectory needs a model; a digit one does not.
  rig_Request circle = rig_Request_init_zero;
  circle.which_body = rig_Request_load_trajectory_tag;
  circle.body.load_trajectory.shape = rig_TrajectoryShape_TRAJECTORY_CIRCLE;
  circle.body.load_trajectory.radius = 10;
  ASSERT_EQ(call(circle).error, rig_ErrorCode_OK);
  ASSERT_EQ(store(Store{}).error, rig_ErrorCode_OK);
  start(false);
  EXPECT_EQ(simple(rig_Request_play_stored_tag).error, rig_ErrorCode_ERR_NO_MODEL);
  EXPECT_EQ(status().point_count, 0u);  // the refusal loaded nothing
  ASSERT_EQ(load_digit_list(4).error, rig_ErrorCode_OK);
  ASSERT_EQ(store(Store{}).error, rig_ErrorCode_OK);
  start(false);
  EXPECT_EQ(simple(rig_Request_play_stored_tag).error, rig_ErrorCode_OK);
  simple(rig_Request_stop_tag);
  // Faulted: refused.
  simple(rig_Request_estop_tag);
  EXPECT_EQ(simple(rig_Request_play_stored_tag).error, rig_ErrorCode_ERR_FAULT);
  // A digit trajectory stored for 3 channels on a board that now has 2: kept, never played.
  simple(rig_Request_clear_fault_tag);
  ASSERT_EQ(store(learned("three", true)).error, rig_ErrorCode_ERR_STORE_OCCUPIED);
  Store boot = learned("three", true);
  boot.replace = true;
  ASSERT_EQ(load_digit_list(4).error, rig_ErrorCode_OK);
  ASSERT_EQ(store(boot).error, rig_ErrorCode_OK);
  start(true, 2);
  EXPECT_EQ(board->player().state(), rig::PlaybackState::kIdle);  // not started at power-up
  EXPECT_EQ(simple(rig_Request_play_stored_tag).error, rig_ErrorCode_ERR_INVALID);
  EXPECT_TRUE(info().boot_trajectory.stored);
}

TEST_F(StoredTrajectoryTest, AnEstopOrAFaultStopsAStoredPlaybackInItsRestOrItsPointsButLinkLossDoesNot) {
  ASSERT_EQ(load_digit_list(5, 100, 300).error, rig_ErrorCode_OK);
  ASSERT_EQ(store(learned("x")).error, rig_ErrorCode_OK);
  // Link loss: a stored playback is standalone, it plays on.
  ASSERT_EQ(simple(rig_Request_play_stored_tag).error, rig_ErrorCode_OK);
  run_for(rig::kDefaultLinkTimeoutMs + 10);
  EXPECT_EQ(board->player().state(), rig::PlaybackState::kDone);
  // The e-stop input during the rest: latched, vented, stopped; nothing plays after clear_fault.
  ASSERT_EQ(simple(rig_Request_play_stored_tag).error, rig_ErrorCode_OK);
  run_for(100);
  ASSERT_TRUE(status().resting);
  p.estop.level = true;
  run_for(rig::kDefaultEstopDebounceMs + 1);
  rig_Status s = status();
  EXPECT_EQ(s.fault, rig_FaultCause_FAULT_ESTOP);
  EXPECT_EQ(s.playback, rig_PlaybackState_PLAYBACK_IDLE);
  EXPECT_FALSE(s.resting);
  p.estop.level = false;
  run_for(rig::kDefaultEstopDebounceMs + 1);
  ASSERT_EQ(simple(rig_Request_clear_fault_tag).error, rig_ErrorCode_OK);
  EXPECT_TRUE(reached(run_for(1000)).empty());
  // The estop request during its points.
  ASSERT_EQ(simple(rig_Request_play_stored_tag).error, rig_ErrorCode_OK);
  run_for(350);
  EXPECT_EQ(first3(), (std::vector<int>{0, 10, 20}));
  std::vector<rig_BoardMessage> sent;
  simple(rig_Request_estop_tag, &sent);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
  EXPECT_EQ(status().playback, rig_PlaybackState_PLAYBACK_IDLE);
  // Eight bad frames (FAULT_BAD_FRAMES) likewise.
  simple(rig_Request_clear_fault_tag);
  ASSERT_EQ(simple(rig_Request_play_stored_tag).error, rig_ErrorCode_OK);
  run_for(450);
  std::vector<uint8_t> bad = rig_test::frame({0x08, 0x01});
  bad[1] ^= 0xFF;  // a CRC mismatch
  for (uint32_t i = 0; i < rig::kBadFramesToFault; ++i) exchange(bad);
  EXPECT_EQ(status().fault, rig_FaultCause_FAULT_BAD_FRAMES);
  EXPECT_EQ(status().playback, rig_PlaybackState_PLAYBACK_IDLE);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
}

TEST_F(StoredTrajectoryTest, APowerCutAtAnyPageWriteOfAStoreBootsThePreviousTrajectoryOrTheNewOne) {
  ASSERT_EQ(load_digit_list(100, 100, 0, 0).error, rig_ErrorCode_OK);
  ASSERT_EQ(store(learned("previous", true)).error, rig_ErrorCode_OK);
  const std::vector<uint8_t> before = p.flash.bytes;
  const int pages = 1 + int((rig::kMaxStoredPoints * 15 + 255) / 256);
  for (int k = 0; k <= pages; ++k) {
    p.flash.bytes = before;
    start();
    simple(rig_Request_stop_tag);
    ASSERT_EQ(load_digit_list(rig::kMaxStoredPoints, 100, 0, 7).error, rig_ErrorCode_OK);
    p.flash.fail_after = k;
    p.flash.tear = true;
    Store next = learned("next", true);
    next.replace = true;
    EXPECT_EQ(store(next).error, k < pages ? rig_ErrorCode_ERR_STORAGE : rig_ErrorCode_OK) << k;
    p.flash.fail_after = -1;
    p.flash.tear = false;
    p.dac.events.clear();
    p.clock.now = 0;
    start();  // power back: the board boots what the store holds
    const rig_StoredTrajectory b = info().boot_trajectory;
    const bool is_new = k >= pages;
    EXPECT_STREQ(b.name, is_new ? "next" : "previous") << "cut at write " << k;
    EXPECT_EQ(b.point_count, is_new ? rig::kMaxStoredPoints : 100u) << "cut at write " << k;
    const Digits c = command(0, is_new ? 7 : 0);
    EXPECT_EQ(first3(), (std::vector<int>{c[0], c[1], c[2]})) << "cut at write " << k;
  }
}

TEST_F(StoredTrajectoryTest, ALoadedTrajectoryCarriesItsRestAndStatusTellsWhereItCameFrom) {
  rig_Request line = rig_Request_init_zero;
  line.which_body = rig_Request_load_trajectory_tag;
  line.body.load_trajectory.shape = rig_TrajectoryShape_TRAJECTORY_WAYPOINTS;
  line.body.load_trajectory.waypoints_count = 2;
  line.body.load_trajectory.waypoints[0] = rig_Vec3{4, 5, 6};
  line.body.load_trajectory.waypoints[1] = rig_Vec3{7, 8, 9};
  line.body.load_trajectory.dwell_ms = 100;
  line.body.load_trajectory.rest_ms = 250;
  line.body.load_trajectory.loops = 2;
  ASSERT_EQ(call(line).error, rig_ErrorCode_OK);
  EXPECT_EQ(status().trajectory_kind, rig_TrajectoryKind_TRAJECTORY_KIND_TARGETS);
  ASSERT_EQ(set_digits_all(30).error, rig_ErrorCode_OK);
  ASSERT_EQ(simple(rig_Request_play_tag).error, rig_ErrorCode_OK);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));  // play vents for the rest
  EXPECT_TRUE(status().resting);
  run_for(250);
  EXPECT_EQ(first3(), (std::vector<int>{4, 5, 6}));
  run_for(200);  // the second point, then loop 1 rests vented again
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
  EXPECT_TRUE(status().resting);
  EXPECT_EQ(status().loop_index, 1u);
  run_for(250);
  EXPECT_EQ(first3(), (std::vector<int>{4, 5, 6}));
  line.body.load_trajectory.rest_ms = rig::kMaxRestMs + 1;
  simple(rig_Request_stop_tag);
  EXPECT_EQ(call(line).error, rig_ErrorCode_ERR_INVALID);
  // start_at_boot stores it (from_store), a later load is not the stored one.
  line.body.load_trajectory.rest_ms = 0;
  line.body.load_trajectory.start_at_boot = true;
  ASSERT_EQ(call(line).error, rig_ErrorCode_OK);
  EXPECT_TRUE(status().from_store);
  line.body.load_trajectory.start_at_boot = false;
  ASSERT_EQ(call(line).error, rig_ErrorCode_OK);
  EXPECT_FALSE(status().from_store);
  start();
  EXPECT_TRUE(status().from_store);  // loaded from the store at power-up
}

}  // namespace
