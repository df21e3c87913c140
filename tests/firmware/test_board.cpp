// The board end to end through its ports: every request answered, bad frames answered with
// FrameError and no output change, invalid requests refused, faults, link loss, playback,
// standalone boot. The model is a one-cluster identity model built here from the public
// ModelTables layout, so expected digits are plain arithmetic; one test uses the default model.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "board_fakes.hpp"
#include "rig/board.hpp"
#include "rig/model.hpp"

namespace {

using rig_test::FakePorts;

// digits = clamp(I (s - w), 0, 255) with w = (0, 0, 0): a target (a, b, c) mm asks for
// digits (a, b, c).
const uint8_t kIdentityId[16] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16};
const float kIdentityGain[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
const float kIdentityOffset[3] = {0, 0, 0};
const float kIdentityLower[3] = {0, 0, 0};
const float kIdentityUpper[3] = {255, 255, 255};
const rig::TreeNode kNoNodes[1] = {{0, 0, 0, 0}};
const rig::ModelTables kIdentityTables = {kIdentityId, 3,      1,       1,
                                          0,           0,      kNoNodes, kIdentityGain,
                                          kIdentityOffset, kIdentityLower, kIdentityUpper};

class BoardTest : public ::testing::Test {
 protected:
  void SetUp() override { start(); }

  void start(const rig::Model* model = nullptr) {
    static const rig::Model identity(&kIdentityTables);
    ASSERT_TRUE(identity.loaded());
    board = std::make_unique<rig::Board>(p.ports(), model ? *model : identity, rig::BoardConfig{});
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
  EXPECT_EQ(r.body.info.protocol_version, 1u);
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
  // seq 3, field 30 (reserved for model upload) as an empty sub-message: F2 01 00.
  const auto messages = exchange(rig_test::frame({0x08, 0x03, 0xF2, 0x01, 0x00}));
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
  static const rig::Model none;
  start(&none);
  EXPECT_EQ(set_target(1, 2, 3).error, rig_ErrorCode_ERR_NO_MODEL);
  EXPECT_EQ(simple(rig_Request_get_info_tag).body.info.model_id.size, 0);
}

TEST_F(BoardTest, SetTargetWithTheDefaultModelMatchesItsInverse) {
  start(&rig::default_model());
  const float target[3] = {5.0f, -3.0f, -120.0f};
  const rig::InverseResult expected = rig::default_model().inverse(target);
  const rig_Response r = set_target(target[0], target[1], target[2]);
  ASSERT_EQ(r.error, rig_ErrorCode_OK);
  EXPECT_EQ(r.body.target.cluster, expected.cluster);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(r.body.target.digits[c], std::min<uint32_t>(expected.digits[c], 82));
  }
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
  ASSERT_FALSE(p.store.blob.empty());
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

  // Loading a trajectory without start_at_boot removes the boot trajectory.
  load_waypoints({{1, 1, 1}}, 100, false);
  EXPECT_TRUE(p.store.blob.empty());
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
