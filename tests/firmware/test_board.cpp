// The board end to end through its ports: every request answered, bad frames answered with
// FrameError and no output change, invalid requests refused, faults, link loss, playback,
// standalone boot. The model is a one-cluster identity image (model_image_builder.hpp), so
// expected digits are plain arithmetic; one test uses the compiled-in model.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "board_fakes.hpp"
#include "model_image_builder.hpp"
#include "rig/board.hpp"
#include "rig/crc32.hpp"
#include "rig/store.hpp"
#include "rig/model.hpp"

namespace {

using rig_test::FakePorts;

class BoardTest : public ::testing::Test {
 protected:
  void SetUp() override { start(); }

  // A new board over the same ports (a reset): the identity model of model_image_builder.hpp
  // unless an image is given.
  void start(const std::vector<uint8_t>* image = nullptr) {
    static const std::vector<uint8_t> identity = rig_test::build_image(rig_test::identity_spec());
    const std::vector<uint8_t>& bytes = image ? *image : identity;
    board = std::make_unique<rig::Board>(p.ports(), rig::ModelImage{bytes.data(), bytes.size()},
                                         rig::BoardConfig{});
    board->begin();
  }
  void start_with(const rig::ModelImage& image) {
    board = std::make_unique<rig::Board>(p.ports(), image, rig::BoardConfig{});
    board->begin();
  }

  // Sends frames, polls until the input is consumed, returns what the board sent.
  std::vector<rig_BoardMessage> exchange(const std::vector<uint8_t>& bytes) {
    p.link.output.clear();
    p.link.send(bytes);
    for (int i = 0; i < 100 && !p.link.input.empty(); ++i) board->poll();
    board->poll();
    return rig_test::decode_messages(p.link.output);
  }

  rig_Response call(rig_Request request) {
    request.seq = ++seq;
    const auto messages = exchange(rig_test::request_frame(request));
    for (const auto& m : messages) {
      if (m.which_kind == rig_BoardMessage_response_tag) {
        EXPECT_EQ(m.kind.response.seq, request.seq);
        return m.kind.response;
      }
    }
    ADD_FAILURE() << "no response";
    return rig_Response{};
  }

  rig_Response set_digits(std::vector<uint32_t> digits) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_set_digits_tag;
    r.body.set_digits.digits_count = static_cast<pb_size_t>(digits.size());
    for (size_t i = 0; i < digits.size(); ++i) r.body.set_digits.digits[i] = digits[i];
    return call(r);
  }

  rig_Response simple(pb_size_t tag) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = tag;
    return call(r);
  }

  rig_Response set_target(float x, float y, float z) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_set_target_tag;
    r.body.set_target = rig_SetTarget{x, y, z};
    return call(r);
  }

  rig_Response load_waypoints(const std::vector<rig_Vec3>& points, uint32_t dwell_ms,
                              bool start_at_boot = false, bool standalone = false) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_load_trajectory_tag;
    rig_LoadTrajectory& t = r.body.load_trajectory;
    t.shape = rig_TrajectoryShape_TRAJECTORY_WAYPOINTS;
    t.waypoints_count = static_cast<pb_size_t>(points.size());
    for (size_t i = 0; i < points.size(); ++i) t.waypoints[i] = points[i];
    t.dwell_ms = dwell_ms;
    t.start_at_boot = start_at_boot;
    t.standalone = standalone;
    return call(r);
  }

  // True when the messages carry a fault_raised telemetry with this cause.
  static bool raised(const std::vector<rig_BoardMessage>& messages, rig_FaultCause cause) {
    for (const auto& m : messages) {
      if (m.which_kind == rig_BoardMessage_telemetry_tag &&
          m.kind.telemetry.which_event == rig_Telemetry_fault_raised_tag &&
          m.kind.telemetry.event.fault_raised == cause) {
        return true;
      }
    }
    return false;
  }

  std::vector<int> dac() const { return p.dac.outputs(); }
  std::vector<int> first3() const { auto o = dac(); return {o[0], o[1], o[2]}; }

  FakePorts p;
  std::unique_ptr<rig::Board> board;
  uint32_t seq = 0;
};

TEST_F(BoardTest, BeginZeroesOutputsBeforeAnythingElse) {
  ASSERT_GE(p.dac.events.size(), 9u);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(p.dac.events[i].word & 0xFF, 0);
  EXPECT_TRUE(p.dac.events[8].ldac);
  EXPECT_EQ(dac(), std::vector<int>(8, 0));
  EXPECT_GE(p.watchdog.kicks, 1);
}

TEST_F(BoardTest, EveryPollKicksTheWatchdog) {
  const int before = p.watchdog.kicks;
  for (int i = 0; i < 5; ++i) board->poll();
  EXPECT_EQ(p.watchdog.kicks, before + 5);
}

TEST_F(BoardTest, InfoReportsBoardAndModel) {
  const rig_Response r = simple(rig_Request_get_info_tag);
  EXPECT_EQ(r.error, rig_ErrorCode_OK);
  ASSERT_EQ(r.which_body, rig_Response_info_tag);
  EXPECT_EQ(r.body.info.protocol_version, 2u);
  EXPECT_STREQ(r.body.info.board_id, "due");
  EXPECT_EQ(r.body.info.channel_count, 3u);
  ASSERT_EQ(r.body.info.max_digit_count, 3);
  EXPECT_EQ(r.body.info.max_digit[0], 82u);
  EXPECT_EQ(r.body.info.link_timeout_ms, 2000u);
  ASSERT_EQ(r.body.info.model_id.size, 16);
  EXPECT_EQ(r.body.info.model_id.bytes[15], 16);
  EXPECT_EQ(r.body.info.model_clusters, 1u);
  EXPECT_FALSE(r.body.info.watchdog_reset);
  EXPECT_EQ(r.body.info.waypoint_capacity, rig::kMaxWaypoints);
}

TEST_F(BoardTest, SetDigitsDrivesTheDacWithOneLdac) {
  p.dac.events.clear();
  const rig_Response r = set_digits({10, 20, 30});
  EXPECT_EQ(r.error, rig_ErrorCode_OK);
  ASSERT_EQ(r.which_body, rig_Response_digits_tag);
  EXPECT_FALSE(r.body.digits.clamped);
  EXPECT_EQ(first3(), (std::vector<int>{10, 20, 30}));
  ASSERT_EQ(p.dac.events.size(), 4u);
  EXPECT_TRUE(p.dac.events[3].ldac);
}

TEST_F(BoardTest, SetDigitsAboveTheLimitIsClampedAndReported) {
  const rig_Response r = set_digits({200, 82, 83});
  EXPECT_EQ(r.error, rig_ErrorCode_OK);
  EXPECT_TRUE(r.body.digits.clamped);
  EXPECT_EQ(r.body.digits.digits[0], 82u);
  EXPECT_EQ(r.body.digits.digits[2], 82u);
  EXPECT_EQ(first3(), (std::vector<int>{82, 82, 82}));
}

TEST_F(BoardTest, FewerDigitsSetTheRemainingChannelsToZero) {
  set_digits({10, 20, 30});
  set_digits({5});
  EXPECT_EQ(first3(), (std::vector<int>{5, 0, 0}));
}

TEST_F(BoardTest, InvalidSetDigitsIsRefusedAndChangesNothing) {
  set_digits({10, 20, 30});
  const size_t events = p.dac.events.size();
  EXPECT_EQ(set_digits({1, 2, 3, 4}).error, rig_ErrorCode_ERR_INVALID);  // more than 3 channels
  EXPECT_EQ(set_digits({1, 256, 3}).error, rig_ErrorCode_ERR_INVALID);   // not a digit
  EXPECT_EQ(p.dac.events.size(), events);
  EXPECT_EQ(first3(), (std::vector<int>{10, 20, 30}));
}

TEST_F(BoardTest, SetLimitsRaisesTheClampForMcKibben) {
  rig_Request r = rig_Request_init_zero;
  r.which_body = rig_Request_set_limits_tag;
  r.body.set_limits.max_digit_count = 3;
  for (int i = 0; i < 3; ++i) r.body.set_limits.max_digit[i] = 117;
  r.body.set_limits.link_timeout_ms = 750;
  const rig_Response limits = call(r);
  ASSERT_EQ(limits.error, rig_ErrorCode_OK);
  EXPECT_EQ(limits.body.info.max_digit[1], 117u);
  EXPECT_EQ(limits.body.info.link_timeout_ms, 750u);
  const rig_Response d = set_digits({117, 118, 0});
  EXPECT_TRUE(d.body.digits.clamped);
  EXPECT_EQ(first3(), (std::vector<int>{117, 117, 0}));

  r.body.set_limits.max_digit[0] = 300;
  EXPECT_EQ(call(r).error, rig_ErrorCode_ERR_INVALID);
  r.body.set_limits.max_digit[0] = 117;
  r.body.set_limits.link_timeout_ms = 10;  // below the minimum
  EXPECT_EQ(call(r).error, rig_ErrorCode_ERR_INVALID);
}

TEST_F(BoardTest, BadFramesGetFrameErrorsAndChangeNoOutput) {
  set_digits({10, 20, 30});
  const size_t events = p.dac.events.size();

  std::vector<uint8_t> crc_bad = rig_test::frame({0x08, 0x07, 0x5A, 0x00});
  crc_bad[2] ^= 0x10;
  std::vector<uint8_t> truncated = {0x09, 0x08, 0x01, 0x00};
  std::vector<uint8_t> oversize(rig::kMaxEncodedFrame + 20, 0x42);
  oversize.push_back(0);
  std::vector<uint8_t> undecodable = rig_test::frame({0x08, 0x07, 0x5A, 0x05, 0xFF});  // sub-message runs past the end
  const std::vector<std::pair<std::vector<uint8_t>, rig_ErrorCode>> cases = {
      {crc_bad, rig_ErrorCode_ERR_CRC},
      {truncated, rig_ErrorCode_ERR_DECODE},
      {oversize, rig_ErrorCode_ERR_OVERSIZE},
      {undecodable, rig_ErrorCode_ERR_DECODE}};
  uint32_t expected_bad = 0;
  for (const auto& [bytes, code] : cases) {
    const auto messages = exchange(bytes);
    ASSERT_EQ(messages.size(), 1u);
    ASSERT_EQ(messages[0].which_kind, rig_BoardMessage_frame_error_tag);
    EXPECT_EQ(messages[0].kind.frame_error.error, code);
    EXPECT_EQ(messages[0].kind.frame_error.bad_frames, ++expected_bad);
  }
  EXPECT_EQ(p.dac.events.size(), events);
  EXPECT_EQ(first3(), (std::vector<int>{10, 20, 30}));
}

TEST_F(BoardTest, UndecodableRequestReportsItsSeqWhenReadable) {
  // seq = 7 (08 07), then set_digits (5A) with a length running past the end.
  const auto messages = exchange(rig_test::frame({0x08, 0x07, 0x5A, 0x05, 0xFF}));
  ASSERT_EQ(messages.size(), 1u);
  EXPECT_EQ(messages[0].kind.frame_error.seq, 7u);
}

TEST_F(BoardTest, UnknownBodyIsUnsupported) {
  // seq 3, field 45 (free for later use) as an empty sub-message: EA 02 00.
  const auto messages = exchange(rig_test::frame({0x08, 0x03, 0xEA, 0x02, 0x00}));
  ASSERT_EQ(messages.size(), 1u);
  ASSERT_EQ(messages[0].which_kind, rig_BoardMessage_response_tag);
  EXPECT_EQ(messages[0].kind.response.seq, 3u);
  EXPECT_EQ(messages[0].kind.response.error, rig_ErrorCode_ERR_UNSUPPORTED);
}

TEST_F(BoardTest, GarbageBetweenFramesDoesNotLoseTheRequests) {
  rig_Request a = rig_Request_init_zero;
  a.seq = 41;
  a.which_body = rig_Request_heartbeat_tag;
  rig_Request b = a;
  b.seq = 42;
  std::vector<uint8_t> bytes = rig_test::request_frame(a);
  for (uint8_t g : {0x55, 0xAA, 0x01, 0x00}) bytes.push_back(g);
  const auto fb = rig_test::request_frame(b);
  bytes.insert(bytes.end(), fb.begin(), fb.end());
  const auto messages = exchange(bytes);
  ASSERT_EQ(messages.size(), 3u);
  EXPECT_EQ(messages[0].kind.response.seq, 41u);
  EXPECT_EQ(messages[1].which_kind, rig_BoardMessage_frame_error_tag);
  EXPECT_EQ(messages[2].kind.response.seq, 42u);
}

TEST_F(BoardTest, EightBadFramesLatchAFaultUntilClearFault) {
  set_digits({40, 40, 40});
  std::vector<uint8_t> bad = rig_test::frame({0x08, 0x01});
  bad[1] ^= 0xFF;
  std::vector<uint8_t> burst;
  for (uint32_t i = 0; i < rig::kBadFramesToFault; ++i) burst.insert(burst.end(), bad.begin(), bad.end());
  EXPECT_TRUE(raised(exchange(burst), rig_FaultCause_FAULT_BAD_FRAMES));
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));

  EXPECT_EQ(set_digits({10, 10, 10}).error, rig_ErrorCode_ERR_FAULT);
  EXPECT_EQ(set_target(1, 2, 3).error, rig_ErrorCode_ERR_FAULT);
  load_waypoints({{1, 2, 3}}, 100);
  EXPECT_EQ(simple(rig_Request_play_tag).error, rig_ErrorCode_ERR_FAULT);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
  const rig_Response status = simple(rig_Request_get_status_tag);
  EXPECT_EQ(status.body.status.fault, rig_FaultCause_FAULT_BAD_FRAMES);

  const rig_Response cleared = simple(rig_Request_clear_fault_tag);
  EXPECT_EQ(cleared.error, rig_ErrorCode_OK);
  EXPECT_EQ(cleared.body.status.fault, rig_FaultCause_FAULT_NONE);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));  // clearing does not re-pressurise
  EXPECT_EQ(set_digits({10, 10, 10}).error, rig_ErrorCode_OK);
}

TEST_F(BoardTest, LinkLossVentsWhenTheHostGoesSilent) {
  set_digits({30, 30, 30});
  p.clock.now += 1999;
  board->poll();
  EXPECT_EQ(first3(), (std::vector<int>{30, 30, 30}));
  simple(rig_Request_heartbeat_tag);  // any valid frame keeps the link alive
  p.clock.now += 2000;
  board->poll();
  EXPECT_EQ(first3(), (std::vector<int>{30, 30, 30}));
  p.link.output.clear();
  p.clock.now += 1;
  board->poll();
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
  const auto messages = rig_test::decode_messages(p.link.output);
  ASSERT_EQ(messages.size(), 1u);
  EXPECT_EQ(messages[0].kind.telemetry.which_event, rig_Telemetry_link_lost_tag);
  EXPECT_TRUE(simple(rig_Request_get_status_tag).body.status.link_lost);
  set_digits({1, 1, 1});
  EXPECT_FALSE(simple(rig_Request_get_status_tag).body.status.link_lost);
}

TEST_F(BoardTest, BadFramesAreNotLinkActivity) {
  set_digits({30, 30, 30});
  std::vector<uint8_t> bad = rig_test::frame({0x08, 0x01});
  bad[1] ^= 0xFF;
  p.clock.now += 1500;
  exchange(bad);
  p.clock.now += 600;
  board->poll();
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
}

TEST_F(BoardTest, SetTargetRunsTheInverseThenTheLimits) {
  const rig_Response r = set_target(10.4f, 20.6f, 300.0f);
  ASSERT_EQ(r.error, rig_ErrorCode_OK);
  ASSERT_EQ(r.which_body, rig_Response_target_tag);
  EXPECT_EQ(r.body.target.cluster, 0u);
  ASSERT_EQ(r.body.target.digits_count, 3);
  EXPECT_EQ(r.body.target.digits[0], 10u);
  EXPECT_EQ(r.body.target.digits[1], 21u);
  EXPECT_EQ(r.body.target.digits[2], 82u);  // 300 -> 255 by the model bounds -> 82 by the limit
  EXPECT_TRUE(r.body.target.clamped);
  EXPECT_EQ(first3(), (std::vector<int>{10, 21, 82}));
}

TEST_F(BoardTest, NonFiniteTargetIsInvalidAndChangesNothing) {
  set_digits({5, 6, 7});
  const size_t events = p.dac.events.size();
  EXPECT_EQ(set_target(NAN, 0, 0).error, rig_ErrorCode_ERR_INVALID);
  EXPECT_EQ(set_target(0, INFINITY, 0).error, rig_ErrorCode_ERR_INVALID);
  EXPECT_EQ(p.dac.events.size(), events);
}

TEST_F(BoardTest, SetTargetWithoutAModelIsRefused) {
  start_with(rig::ModelImage{nullptr, 0});
  EXPECT_EQ(set_target(1, 2, 3).error, rig_ErrorCode_ERR_NO_MODEL);
  const rig_Response info = simple(rig_Request_get_info_tag);
  EXPECT_EQ(info.body.info.model_id.size, 0);
  EXPECT_EQ(info.body.info.model_origin, rig_ModelOrigin_MODEL_NONE);
}

TEST_F(BoardTest, SetTargetWithTheCompiledInModelMatchesItsInverse) {
  start_with(rig::compiled_in_model());
  const rig::Model model(rig::compiled_in_model());
  ASSERT_TRUE(model.loaded());
  const float target[3] = {5.0f, -3.0f, -180.0f};
  const uint8_t limits[8] = {82, 82, 82, 82, 82, 82, 82, 82};
  const rig::InverseResult expected = model.inverse(target, limits);
  const rig_Response r = set_target(target[0], target[1], target[2]);
  ASSERT_EQ(r.error, rig_ErrorCode_OK);
  EXPECT_EQ(r.body.target.cluster, expected.cluster);
  for (int c = 0; c < 3; ++c) EXPECT_EQ(r.body.target.digits[c], expected.digits[c]);
  EXPECT_EQ(simple(rig_Request_get_info_tag).body.info.model_origin,
            rig_ModelOrigin_MODEL_COMPILED_IN);
}

TEST_F(BoardTest, PlaybackCommandsEachPointWithTelemetryAndFinishesVented) {
  ASSERT_EQ(load_waypoints({{10, 10, 10}, {20, 30, 40}}, 100).error, rig_ErrorCode_OK);
  EXPECT_EQ(set_digits({1, 1, 1}).error, rig_ErrorCode_OK);
  p.link.output.clear();
  rig_Request play = rig_Request_init_zero;
  play.which_body = rig_Request_play_tag;
  const rig_Response started = call(play);
  ASSERT_EQ(started.error, rig_ErrorCode_OK);
  EXPECT_EQ(started.body.status.playback, rig_PlaybackState_PLAYBACK_PLAYING);
  EXPECT_EQ(started.body.status.point_count, 2u);
  EXPECT_EQ(first3(), (std::vector<int>{10, 10, 10}));
  EXPECT_EQ(set_digits({1, 1, 1}).error, rig_ErrorCode_ERR_BUSY);

  std::vector<rig_BoardMessage> telemetry;
  for (int ms = 0; ms < 250; ++ms) {
    p.clock.now += 1;
    p.link.output.clear();
    board->poll();
    for (const auto& m : rig_test::decode_messages(p.link.output)) telemetry.push_back(m);
    if (ms == 150) {
      EXPECT_EQ(first3(), (std::vector<int>{20, 30, 40}));
    }
  }
  ASSERT_EQ(telemetry.size(), 2u);
  EXPECT_EQ(telemetry[0].kind.telemetry.which_event, rig_Telemetry_point_reached_tag);
  const rig_PointReached& reached = telemetry[0].kind.telemetry.event.point_reached;
  EXPECT_EQ(reached.index, 1u);
  EXPECT_EQ(reached.target.z, 40.0f);
  EXPECT_EQ(reached.digits[2], 40u);
  EXPECT_EQ(telemetry[1].kind.telemetry.event.playback, rig_PlaybackState_PLAYBACK_DONE);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
}

TEST_F(BoardTest, PauseHoldsAndStopVents) {
  load_waypoints({{10, 10, 10}, {20, 20, 20}}, 100);
  simple(rig_Request_play_tag);
  p.clock.now += 50;
  EXPECT_EQ(simple(rig_Request_pause_tag).body.status.playback, rig_PlaybackState_PLAYBACK_PAUSED);
  p.clock.now += 1000;
  board->poll();
  EXPECT_EQ(first3(), (std::vector<int>{10, 10, 10}));
  EXPECT_EQ(simple(rig_Request_play_tag).body.status.playback, rig_PlaybackState_PLAYBACK_PLAYING);
  p.clock.now += 50;
  board->poll();
  EXPECT_EQ(first3(), (std::vector<int>{20, 20, 20}));
  const rig_Response stopped = simple(rig_Request_stop_tag);
  EXPECT_EQ(stopped.body.status.playback, rig_PlaybackState_PLAYBACK_IDLE);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
}

TEST_F(BoardTest, TheResponseToPlayPrecedesTheTelemetryItCauses) {
  load_waypoints({{10, 20, 30}, {20, 20, 20}}, 100);
  rig_Request play = rig_Request_init_zero;
  play.seq = 77;
  play.which_body = rig_Request_play_tag;
  const auto messages = exchange(rig_test::request_frame(play));
  ASSERT_EQ(messages.size(), 3u);
  ASSERT_EQ(messages[0].which_kind, rig_BoardMessage_response_tag);
  EXPECT_EQ(messages[0].kind.response.seq, 77u);
  EXPECT_EQ(messages[0].kind.response.body.status.digits[1], 20u);  // point 0 already applied
  ASSERT_EQ(messages[1].which_kind, rig_BoardMessage_telemetry_tag);
  EXPECT_EQ(messages[1].kind.telemetry.event.playback, rig_PlaybackState_PLAYBACK_PLAYING);
  ASSERT_EQ(messages[2].kind.telemetry.which_event, rig_Telemetry_point_reached_tag);
  EXPECT_EQ(messages[2].kind.telemetry.event.point_reached.index, 0u);
  EXPECT_EQ(messages[2].kind.telemetry.event.point_reached.digits[2], 30u);
}

TEST_F(BoardTest, PlayWithoutATrajectoryIsRefused) {
  EXPECT_EQ(simple(rig_Request_play_tag).error, rig_ErrorCode_ERR_NO_TRAJECTORY);
}

TEST_F(BoardTest, InvalidTrajectoryIsRefusedAndKeepsTheOldOne) {
  ASSERT_EQ(load_waypoints({{1, 1, 1}, {2, 2, 2}}, 100).error, rig_ErrorCode_OK);
  rig_Request r = rig_Request_init_zero;
  r.which_body = rig_Request_load_trajectory_tag;
  r.body.load_trajectory.shape = rig_TrajectoryShape_TRAJECTORY_CIRCLE;
  r.body.load_trajectory.radius = -5;
  EXPECT_EQ(call(r).error, rig_ErrorCode_ERR_INVALID);
  r.body.load_trajectory.radius = 5;
  r.body.load_trajectory.spacing = NAN;
  EXPECT_EQ(call(r).error, rig_ErrorCode_ERR_INVALID);
  r.body.load_trajectory.shape = static_cast<rig_TrajectoryShape>(9);
  EXPECT_EQ(call(r).error, rig_ErrorCode_ERR_INVALID);
  EXPECT_EQ(simple(rig_Request_get_status_tag).body.status.point_count, 2u);
}

TEST_F(BoardTest, GeneratedCircleLoadsWithTheSpecPointCount) {
  rig_Request r = rig_Request_init_zero;
  r.which_body = rig_Request_load_trajectory_tag;
  r.body.load_trajectory.shape = rig_TrajectoryShape_TRAJECTORY_CIRCLE;
  r.body.load_trajectory.has_centre = true;
  r.body.load_trajectory.centre = rig_Vec3{0, 0, 50};
  r.body.load_trajectory.radius = 10;  // 2 pi 10 / 4 = 15.7 -> 16 points
  const rig_Response loaded = call(r);
  ASSERT_EQ(loaded.error, rig_ErrorCode_OK);
  EXPECT_EQ(loaded.body.status.point_count, 16u);
}

TEST_F(BoardTest, LinkLossStopsHostedPlaybackButNotStandalone) {
  load_waypoints({{10, 10, 10}, {20, 20, 20}}, 10000);
  simple(rig_Request_play_tag);
  p.clock.now += 2001;
  board->poll();
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
  EXPECT_EQ(board->player().state(), rig::PlaybackState::kIdle);

  load_waypoints({{10, 10, 10}, {20, 20, 20}}, 10000, false, true);
  simple(rig_Request_play_tag);
  p.clock.now += 9000;
  board->poll();
  EXPECT_EQ(first3(), (std::vector<int>{10, 10, 10}));
  EXPECT_EQ(board->player().state(), rig::PlaybackState::kPlaying);
}

TEST_F(BoardTest, StartAtBootTrajectoryPlaysStandaloneAfterReset) {
  ASSERT_EQ(load_waypoints({{11, 12, 13}, {21, 22, 23}}, 500, true).error, rig_ErrorCode_OK);
  ASSERT_GT(p.flash.writes, 0);
  // Reset: a new board on the same store, no host ever talks to it.
  p.dac.events.clear();
  p.clock.now = 0;
  start();
  EXPECT_EQ(p.dac.events[8].ldac, true);  // zeroed first
  EXPECT_EQ(first3(), (std::vector<int>{11, 12, 13}));
  for (int i = 0; i < 600; ++i) {
    p.clock.now += 10;  // 6 s of silence: well past the link timeout
    board->poll();
    if (p.clock.now == 700) {
      EXPECT_EQ(first3(), (std::vector<int>{21, 22, 23}));
    }
  }
  EXPECT_EQ(board->player().state(), rig::PlaybackState::kDone);
  const rig_Response info = simple(rig_Request_get_info_tag);
  EXPECT_TRUE(info.body.info.boot_trajectory.present);
  EXPECT_EQ(info.body.info.boot_trajectory.point_count, 2u);
  EXPECT_EQ(info.body.info.boot_trajectory.dwell_ms, 500u);

  // A trajectory loaded without start_at_boot leaves the stored one; only a clear removes it.
  load_waypoints({{1, 1, 1}}, 100, false);
  EXPECT_TRUE(simple(rig_Request_get_info_tag).body.info.boot_trajectory.present);
  EXPECT_EQ(simple(rig_Request_clear_boot_trajectory_tag).error, rig_ErrorCode_OK);
  EXPECT_FALSE(simple(rig_Request_get_info_tag).body.info.has_boot_trajectory);
  p.dac.events.clear();
  start();
  EXPECT_EQ(board->player().state(), rig::PlaybackState::kIdle);  // nothing plays after reset
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
}

TEST_F(BoardTest, StartAtBootWithoutStorageIsAnErrorAndStoresNothing) {
  p.flash.bytes.clear();  // a board without persistent storage
  start();
  EXPECT_FALSE(simple(rig_Request_get_info_tag).body.info.persistent_storage);
  EXPECT_EQ(load_waypoints({{1, 2, 3}}, 100, true).error, rig_ErrorCode_ERR_STORAGE);
  EXPECT_EQ(simple(rig_Request_clear_boot_trajectory_tag).error, rig_ErrorCode_ERR_STORAGE);
}

TEST_F(BoardTest, FlashThatKeepsNothingTakesUploadsButNoBootTrajectoryNorPersist) {
  p.flash.keeps_pages = false;  // the virtual Due without a store file
  start();
  const rig_Info info = simple(rig_Request_get_info_tag).body.info;
  EXPECT_FALSE(info.persistent_storage);
  EXPECT_EQ(info.model_capacity, rig::kModelCapacity);
  EXPECT_EQ(load_waypoints({{1, 2, 3}}, 100, true).error, rig_ErrorCode_ERR_STORAGE);
}

TEST_F(BoardTest, AFailingFlashWriteIsReportedAsAStorageError) {
  p.flash.fail_after = 0;
  EXPECT_EQ(load_waypoints({{1, 2, 3}}, 100, true).error, rig_ErrorCode_ERR_STORAGE);
}

TEST_F(BoardTest, WatchdogResetBootsIntoALatchedFault) {
  p.watchdog.last_reset_was_watchdog = true;
  start();
  const rig_Response info = simple(rig_Request_get_info_tag);
  EXPECT_TRUE(info.body.info.watchdog_reset);
  EXPECT_EQ(simple(rig_Request_get_status_tag).body.status.fault, rig_FaultCause_FAULT_WATCHDOG);
  EXPECT_EQ(set_digits({1, 1, 1}).error, rig_ErrorCode_ERR_FAULT);
  simple(rig_Request_clear_fault_tag);
  EXPECT_EQ(set_digits({1, 1, 1}).error, rig_ErrorCode_OK);
}

TEST_F(BoardTest, EStopVentsAndLatchesUntilClearFault) {
  set_digits({40, 40, 40});
  load_waypoints({{1, 2, 3}}, 100);
  rig_Request estop = rig_Request_init_zero;
  estop.seq = ++seq;
  estop.which_body = rig_Request_estop_tag;
  EXPECT_TRUE(raised(exchange(rig_test::request_frame(estop)), rig_FaultCause_FAULT_ESTOP));
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
  EXPECT_EQ(simple(rig_Request_get_status_tag).body.status.fault, rig_FaultCause_FAULT_ESTOP);
  EXPECT_EQ(set_digits({10, 10, 10}).error, rig_ErrorCode_ERR_FAULT);
  EXPECT_EQ(simple(rig_Request_play_tag).error, rig_ErrorCode_ERR_FAULT);
  EXPECT_EQ(simple(rig_Request_clear_fault_tag).body.status.fault, rig_FaultCause_FAULT_NONE);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));  // clearing does not re-pressurise
  EXPECT_EQ(set_digits({10, 10, 10}).error, rig_ErrorCode_OK);
}

TEST_F(BoardTest, VentAnswersWithZeroDigits) {
  set_digits({30, 30, 30});
  const rig_Response r = simple(rig_Request_vent_tag);
  ASSERT_EQ(r.which_body, rig_Response_digits_tag);
  EXPECT_EQ(r.body.digits.digits[0], 0u);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
}

}  // namespace

// ------------------------------------------------------------------ model upload

class UploadTest : public BoardTest {
 protected:
  // The linear plant of model_image_builder.hpp within the default limits, with its own id,
  // as 8 identical clusters so the image spans several chunks (1,136 bytes: 5 chunks).
  static std::vector<uint8_t> plant_image(uint8_t id_byte = 0xA1, float upper = 82) {
    const rig_test::ImageSpec one = rig_test::linear_plant(8, rig::kFlagQuantize, upper);
    rig_test::ImageSpec s = one;
    s.clusters = 8;
    for (int k = 1; k < 8; ++k) {
      for (auto [to, from] : {std::pair{&s.gain, &one.gain}, {&s.offset, &one.offset},
                              {&s.lower, &one.lower}, {&s.upper, &one.upper},
                              {&s.weights, &one.weights}}) {
        to->insert(to->end(), from->begin(), from->end());
      }
      s.centroids.insert(s.centroids.end(), one.centroids.begin(), one.centroids.end());
    }
    s.id[0] = id_byte;
    return rig_test::build_image(s);
  }

  rig_Response begin(const std::vector<uint8_t>& image, bool persist, uint32_t crc,
                     const uint8_t* id = nullptr) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_model_begin_tag;
    r.body.model_begin.length = static_cast<uint32_t>(image.size());
    r.body.model_begin.crc32 = crc;
    r.body.model_begin.model_id.size = 16;
    std::memcpy(r.body.model_begin.model_id.bytes, id ? id : image.data() + 16, 16);
    r.body.model_begin.persist = persist;
    return call(r);
  }
  rig_Response chunk(const std::vector<uint8_t>& image, size_t offset, bool corrupt = false) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_model_chunk_tag;
    const size_t n = std::min<size_t>(256, image.size() - offset);
    r.body.model_chunk.offset = static_cast<uint32_t>(offset);
    r.body.model_chunk.data.size = static_cast<pb_size_t>(n);
    std::memcpy(r.body.model_chunk.data.bytes, image.data() + offset, n);
    r.body.model_chunk.crc32 = rig::crc32(image.data() + offset, n);
    if (corrupt) r.body.model_chunk.data.bytes[n / 2] ^= 0x10;  // the line flipped a bit
    return call(r);
  }
  rig_Response upload(const std::vector<uint8_t>& image, bool persist) {
    const rig_Response started = begin(image, persist, rig::crc32(image.data(), image.size()));
    if (started.error != rig_ErrorCode_OK) return started;
    for (size_t offset = 0; offset < image.size(); offset += 256) {
      const rig_Response sent = chunk(image, offset);
      if (sent.error != rig_ErrorCode_OK) return sent;
    }
    return simple(rig_Request_model_commit_tag);
  }
  rig_Info info() { return simple(rig_Request_get_info_tag).body.info; }
  bool runs(const std::vector<uint8_t>& image) {
    const rig_Info i = info();
    return i.model_id.size == 16 && std::memcmp(i.model_id.bytes, image.data() + 16, 16) == 0;
  }
};

TEST_F(UploadTest, ACommittedUploadReplacesTheModelAndOnlyThen) {
  const auto image = plant_image();
  ASSERT_EQ(set_target(20, 30, 40).body.target.digits[0], 20u);  // identity model
  ASSERT_EQ(begin(image, false, rig::crc32(image.data(), image.size())).error, rig_ErrorCode_OK);
  for (size_t offset = 0; offset < image.size(); offset += 256) {
    const rig_Response sent = chunk(image, offset);
    ASSERT_EQ(sent.error, rig_ErrorCode_OK);
    EXPECT_EQ(sent.body.upload.received, std::min<size_t>(offset + 256, image.size()));
  }
  EXPECT_EQ(set_target(20, 30, 40).body.target.digits[0], 20u);  // still the old model
  const rig_Response committed = simple(rig_Request_model_commit_tag);
  ASSERT_EQ(committed.error, rig_ErrorCode_OK);
  EXPECT_EQ(committed.body.info.model_origin, rig_ModelOrigin_MODEL_UPLOADED);
  EXPECT_TRUE(runs(image));
  EXPECT_EQ(committed.body.info.model_refine_order, 1u);
  EXPECT_TRUE(committed.body.info.model_quantize);
  const rig_Response solved = set_target(2.0f, -3.0f, 4.6f);  // the plant's exact inverse
  EXPECT_EQ(solved.body.target.digits[0], 60u);
  EXPECT_EQ(solved.body.target.digits[1], 35u);
  EXPECT_EQ(solved.body.target.digits[2], 73u);
  EXPECT_LT(solved.body.target.predicted_error_mm, 0.05f);
  // Not persisted: a reset brings the compiled-in (here: identity) model back.
  start();
  EXPECT_EQ(info().model_origin, rig_ModelOrigin_MODEL_COMPILED_IN);
  EXPECT_FALSE(runs(image));
}

TEST_F(UploadTest, EveryBadUploadIsRefusedAndTheOldModelKeepsRunning) {
  const auto image = plant_image();
  const uint32_t crc = rig::crc32(image.data(), image.size());
  const auto rejected = [](const rig_Response& r, rig_ModelCheck check) {
    return r.error == rig_ErrorCode_ERR_MODEL_REJECTED && r.model_check == check;
  };
  // a chunk corrupted on the way
  ASSERT_EQ(begin(image, false, crc).error, rig_ErrorCode_OK);
  EXPECT_TRUE(rejected(chunk(image, 0, true), rig_ModelCheck_MODEL_CHECK_CHUNK_CRC));
  EXPECT_TRUE(rejected(simple(rig_Request_model_commit_tag), rig_ModelCheck_MODEL_CHECK_INCOMPLETE));
  // chunks out of order, and a commit before the last byte
  ASSERT_EQ(begin(image, false, crc).error, rig_ErrorCode_OK);
  EXPECT_EQ(chunk(image, 256).error, rig_ErrorCode_ERR_INVALID);
  ASSERT_EQ(begin(image, false, crc).error, rig_ErrorCode_OK);
  ASSERT_EQ(chunk(image, 0).error, rig_ErrorCode_OK);
  EXPECT_TRUE(rejected(simple(rig_Request_model_commit_tag), rig_ModelCheck_MODEL_CHECK_INCOMPLETE));
  // the whole image's CRC, the id, the board's limits and channels
  EXPECT_TRUE(rejected(
      [&] { begin(image, false, crc ^ 1); for (size_t o = 0; o < image.size(); o += 256) chunk(image, o);
            return simple(rig_Request_model_commit_tag); }(),
      rig_ModelCheck_MODEL_CHECK_CRC));
  const uint8_t other_id[16] = {9};
  begin(image, false, crc, other_id);
  for (size_t o = 0; o < image.size(); o += 256) chunk(image, o);
  EXPECT_TRUE(rejected(simple(rig_Request_model_commit_tag), rig_ModelCheck_MODEL_CHECK_ID));
  EXPECT_TRUE(rejected(upload(plant_image(0xA2, 100), false), rig_ModelCheck_MODEL_CHECK_LIMITS));
  rig_test::ImageSpec four = rig_test::identity_spec();
  four.channels = 4;
  four.gain.assign(12, 0.5f);
  four.lower.assign(4, 0);
  four.upper.assign(4, 82);
  EXPECT_TRUE(rejected(upload(rig_test::build_image(four), false), rig_ModelCheck_MODEL_CHECK_CHANNELS));
  std::vector<uint8_t> huge(rig::kModelCapacity + 1, 0);
  EXPECT_TRUE(rejected(begin(huge, false, 0), rig_ModelCheck_MODEL_CHECK_TOO_LARGE));
  // a damaged table behind a valid CRC (the host computed the CRC of damaged bytes)
  auto damaged = image;
  damaged[image.size() - 4] = 0xFF;  // a weight becomes NaN
  damaged[image.size() - 3] = 0xFF;
  damaged[image.size() - 2] = 0xFF;
  damaged[image.size() - 1] = 0xFF;
  rig_test::reseal(damaged);
  EXPECT_TRUE(rejected(upload(damaged, false), rig_ModelCheck_MODEL_CHECK_COEFFICIENTS));
  EXPECT_EQ(info().model_origin, rig_ModelOrigin_MODEL_COMPILED_IN);
  EXPECT_EQ(set_target(20, 30, 40).body.target.digits[0], 20u);  // the identity model still runs
}

TEST_F(UploadTest, APersistedModelRunsAfterEveryResetUntilReverted) {
  const auto image = plant_image();
  ASSERT_EQ(upload(image, true).body.info.model_origin, rig_ModelOrigin_MODEL_PERSISTED);
  start();
  EXPECT_EQ(info().model_origin, rig_ModelOrigin_MODEL_PERSISTED);
  EXPECT_TRUE(runs(image));
  EXPECT_EQ(simple(rig_Request_model_revert_tag).body.info.model_origin,
            rig_ModelOrigin_MODEL_COMPILED_IN);
  start();
  EXPECT_EQ(info().model_origin, rig_ModelOrigin_MODEL_COMPILED_IN);
}

TEST_F(UploadTest, APowerCutDuringAPersistedUploadLeavesTheOldModel) {
  const auto old_model = plant_image(0xA1);
  const auto new_model = plant_image(0xB2);
  ASSERT_EQ(upload(old_model, true).error, rig_ErrorCode_OK);
  // The power goes after two more page writes: mid-way through the new image.
  p.flash.fail_after = 2;
  EXPECT_EQ(upload(new_model, true).error, rig_ErrorCode_ERR_STORAGE);
  p.flash.fail_after = -1;
  start();  // the board comes back
  EXPECT_TRUE(runs(old_model));
  EXPECT_EQ(info().model_origin, rig_ModelOrigin_MODEL_PERSISTED);

  // Torn while writing the new boot record: the older record still names the old model.
  ASSERT_EQ(upload(new_model, true).error, rig_ErrorCode_OK);
  const size_t record_pages[2] = {rig::kBootRecordFirstPage, rig::kBootRecordFirstPage + 1};
  // The newest record is the one just written; tear it (half its page garbage).
  rig::Store store(p.flash);
  const uint32_t newest = store.boot_record().sequence;
  for (size_t page : record_pages) {
    uint8_t* bytes = p.flash.bytes.data() + page * rig::kFlashPageSize;
    uint32_t sequence;
    std::memcpy(&sequence, bytes + 4, 4);
    if (sequence == newest) std::memset(bytes + 8, 0x5A, 8);
  }
  start();
  EXPECT_TRUE(runs(old_model));
}

TEST_F(UploadTest, UploadsNeedStorageAndAnIdleBoard) {
  const auto image = plant_image();
  const uint32_t crc = rig::crc32(image.data(), image.size());
  load_waypoints({{1, 1, 1}, {2, 2, 2}}, 1000);
  simple(rig_Request_play_tag);
  EXPECT_EQ(begin(image, false, crc).error, rig_ErrorCode_ERR_BUSY);
  simple(rig_Request_stop_tag);
  p.flash.keeps_pages = false;  // an upload works, a persisted one cannot be kept
  start();
  EXPECT_EQ(begin(image, true, crc).error, rig_ErrorCode_ERR_STORAGE);
  EXPECT_EQ(upload(image, false).body.info.model_origin, rig_ModelOrigin_MODEL_UPLOADED);
  p.flash.bytes.clear();
  start();
  EXPECT_EQ(info().model_capacity, 0u);
  EXPECT_EQ(begin(image, false, crc).error, rig_ErrorCode_ERR_STORAGE);
}

// ------------------------------------------------------------------ e-stop input, bounds, output

TEST_F(BoardTest, TheEstopInputVentsAndLatchesAfterItsDebounce) {
  EXPECT_TRUE(simple(rig_Request_get_info_tag).body.info.estop_input);
  set_digits({40, 40, 40});
  p.estop.level = true;
  p.clock.now += 5;  // a 5 ms glitch is ignored
  board->poll();
  p.estop.level = false;
  p.clock.now += 1;
  board->poll();
  EXPECT_EQ(first3(), (std::vector<int>{40, 40, 40}));
  p.estop.level = true;
  board->poll();
  p.clock.now += rig::kDefaultEstopDebounceMs;
  p.link.output.clear();
  board->poll();
  EXPECT_TRUE(raised(rig_test::decode_messages(p.link.output), rig_FaultCause_FAULT_ESTOP));
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
  const rig_Status status = simple(rig_Request_get_status_tag).body.status;
  EXPECT_TRUE(status.estop_input);
  EXPECT_EQ(status.fault, rig_FaultCause_FAULT_ESTOP);
  EXPECT_EQ(simple(rig_Request_clear_fault_tag).error, rig_ErrorCode_ERR_FAULT);  // still pressed
  p.estop.level = false;
  board->poll();
  p.clock.now += rig::kDefaultEstopDebounceMs;
  board->poll();
  EXPECT_EQ(simple(rig_Request_get_status_tag).body.status.fault, rig_FaultCause_FAULT_ESTOP);
  EXPECT_EQ(simple(rig_Request_clear_fault_tag).error, rig_ErrorCode_OK);  // released: clears
  EXPECT_EQ(set_digits({5, 5, 5}).error, rig_ErrorCode_OK);
}

TEST_F(BoardTest, WithoutAnEstopInputInfoSaysSo) {
  p.estop.wired = false;
  start();
  EXPECT_FALSE(simple(rig_Request_get_info_tag).body.info.estop_input);
}

TEST_F(BoardTest, DwellAndLoopsOutsideTheirBoundsAreInvalid) {
  const rig_Info info = simple(rig_Request_get_info_tag).body.info;
  EXPECT_EQ(info.max_dwell_ms, rig::kMaxDwellMs);
  EXPECT_EQ(info.max_loops, rig::kMaxLoops);
  EXPECT_EQ(load_waypoints({{1, 1, 1}}, rig::kMaxDwellMs + 1).error, rig_ErrorCode_ERR_INVALID);
  EXPECT_EQ(load_waypoints({{1, 1, 1}}, 0xFFFFFFFFu).error, rig_ErrorCode_ERR_INVALID);
  rig_Request r = rig_Request_init_zero;
  r.which_body = rig_Request_load_trajectory_tag;
  r.body.load_trajectory.shape = rig_TrajectoryShape_TRAJECTORY_WAYPOINTS;
  r.body.load_trajectory.waypoints_count = 1;
  r.body.load_trajectory.loops = rig::kMaxLoops + 1;
  EXPECT_EQ(call(r).error, rig_ErrorCode_ERR_INVALID);
  r.body.load_trajectory.waypoints_count = 0;  // an empty chunk, appended or not
  r.body.load_trajectory.loops = 1;
  r.body.load_trajectory.append = true;
  EXPECT_EQ(call(r).error, rig_ErrorCode_ERR_INVALID);
}

TEST_F(BoardTest, TheLongestDwellEndsOnACoarseClockAcrossAWrap) {
  // An accelerated clock steps in big increments and wraps: the playback still ends on time.
  p.clock.now = 0xFFFFFFFFu - 1000;
  start();
  ASSERT_EQ(load_waypoints({{1, 1, 1}, {2, 2, 2}}, rig::kMaxDwellMs, false, true).error,
            rig_ErrorCode_OK);
  simple(rig_Request_play_tag);
  for (int pass = 0; pass < 20 && board->player().state() == rig::PlaybackState::kPlaying; ++pass) {
    p.clock.now += 700000;  // 0.7 of a dwell per poll
    board->poll();
  }
  EXPECT_EQ(board->player().state(), rig::PlaybackState::kDone);
}

TEST_F(BoardTest, AHostThatStopsReadingNeverBlocksTheBoardAndDropsAreCounted) {
  p.link.accepting = 0;  // the host holds the port but reads nothing
  for (int i = 0; i < 40; ++i) {
    rig_Request r = rig_Request_init_zero;
    r.seq = 100 + i;
    r.which_body = rig_Request_get_info_tag;
    p.link.send(rig_test::request_frame(r));
    for (int k = 0; k < 20; ++k) board->poll();
  }
  EXPECT_TRUE(p.link.output.empty());
  p.link.accepting = SIZE_MAX;  // it reads again: first what was still queued, then new answers
  for (int k = 0; k < 20; ++k) board->poll();
  p.link.output.clear();
  const rig_Status status = simple(rig_Request_get_status_tag).body.status;
  EXPECT_GT(status.dropped_frames, 0u);
  EXPECT_EQ(status.dropped_frames, board->dropped_tx_frames());
}
