// The protocol's edge cases, as proto/README.md ("Edge cases") states them: what the board does
// for seq 0, requests without a body, unknown fields, a 0 limit, play while playing, the append
// rules, frames glued onto garbage, what nanopb refuses that protobuf-python would parse, the
// order of link-loss and fault telemetry, partial frames, the wrapping clock, several writers on
// one link, an e-stop held at boot, a power cut while a boot trajectory is saved, and the
// link-timeout lease (protocol 2). Each test
// speaks raw bytes where the case is about bytes, so what it proves is what a client sees.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <vector>

#include "board_fakes.hpp"
#include "model_image_builder.hpp"
#include "rig/board.hpp"
#include "rig/crc32.hpp"

namespace {

using Bytes = std::vector<uint8_t>;
using rig_test::FakePorts;

Bytes concat(std::initializer_list<Bytes> parts) {
  Bytes out;
  for (const Bytes& part : parts) out.insert(out.end(), part.begin(), part.end());
  return out;
}

// A varint field (wire type 0) and a length-delimited field (wire type 2), hand-encoded so a
// test can put on the wire what a conforming encoder would never write.
Bytes varint(uint64_t value) {
  Bytes out;
  do {
    uint8_t byte = value & 0x7F;
    value >>= 7;
    if (value) byte |= 0x80;
    out.push_back(byte);
  } while (value);
  return out;
}
Bytes tag(uint32_t field, uint8_t wire_type) { return varint((uint64_t{field} << 3) | wire_type); }
Bytes varint_field(uint32_t field, uint64_t value) { return concat({tag(field, 0), varint(value)}); }
Bytes bytes_field(uint32_t field, const Bytes& body) {
  return concat({tag(field, 2), varint(body.size()), body});
}

class EdgeTest : public ::testing::Test {
 protected:
  void SetUp() override { start(); }

  // A new board over the same ports (a reset), running the identity model: a target (a, b, c)
  // mm asks for digits (a, b, c).
  void start() {
    board = std::make_unique<rig::Board>(p.ports(), rig::ModelImage{identity.data(), identity.size()},
                                         rig::BoardConfig{});
    board->begin();
  }

  // Sends bytes, polls until they are consumed (the clock stands still), returns what the board sent.
  std::vector<rig_BoardMessage> exchange(const Bytes& bytes) {
    p.link.output.clear();
    p.link.send(bytes);
    for (int i = 0; i < 100 && !p.link.input.empty(); ++i) board->poll();
    board->poll();
    return rig_test::decode_messages(p.link.output);
  }

  // Advances the clock 1 ms per poll for `ms` ms; returns what the board sent meanwhile.
  std::vector<rig_BoardMessage> run_for(uint32_t ms) {
    p.link.output.clear();
    for (uint32_t i = 0; i < ms; ++i) {
      p.clock.now += 1;
      board->poll();
    }
    return rig_test::decode_messages(p.link.output);
  }

  rig_Response call(rig_Request request) {
    request.seq = ++seq;
    const auto messages = exchange(rig_test::request_frame(request));
    for (const auto& m : messages) {
      if (m.which_kind == rig_BoardMessage_response_tag) return m.kind.response;
    }
    ADD_FAILURE() << "no response";
    return rig_Response{};
  }
  rig_Response simple(pb_size_t body) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = body;
    return call(r);
  }
  rig_Response set_digits(std::vector<uint32_t> digits) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_set_digits_tag;
    r.body.set_digits.digits_count = static_cast<pb_size_t>(digits.size());
    for (size_t i = 0; i < digits.size(); ++i) r.body.set_digits.digits[i] = digits[i];
    return call(r);
  }
  rig_Response set_limits(std::vector<uint32_t> max_digit, uint32_t link_timeout_ms = 0) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_set_limits_tag;
    r.body.set_limits.max_digit_count = static_cast<pb_size_t>(max_digit.size());
    for (size_t i = 0; i < max_digit.size(); ++i) r.body.set_limits.max_digit[i] = max_digit[i];
    r.body.set_limits.link_timeout_ms = link_timeout_ms;
    return call(r);
  }
  // SetLimits with only the lease fields (protocol 2).
  rig_Response lease(uint32_t lease_ms, bool end = false, uint32_t configured_ms = 0) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_set_limits_tag;
    r.body.set_limits.link_timeout_lease_ms = lease_ms;
    r.body.set_limits.end_link_timeout_lease = end;
    r.body.set_limits.link_timeout_ms = configured_ms;
    return call(r);
  }
  rig_Response set_target(float x, float y, float z) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_set_target_tag;
    r.body.set_target = rig_SetTarget{x, y, z};
    return call(r);
  }

  struct Load {
    std::vector<rig_Vec3> points;
    bool append = false;
    uint32_t dwell_ms = 100;
    uint32_t loops = 0;
    bool standalone = false;
    bool start_at_boot = false;
  };
  static rig_Request load_request(const Load& load) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_load_trajectory_tag;
    rig_LoadTrajectory& t = r.body.load_trajectory;
    t.shape = rig_TrajectoryShape_TRAJECTORY_WAYPOINTS;
    t.waypoints_count = static_cast<pb_size_t>(load.points.size());
    for (size_t i = 0; i < load.points.size(); ++i) t.waypoints[i] = load.points[i];
    t.append = load.append;
    t.dwell_ms = load.dwell_ms;
    t.loops = load.loops;
    t.standalone = load.standalone;
    t.start_at_boot = load.start_at_boot;
    return r;
  }
  rig_Response load(const Load& l) { return call(load_request(l)); }
  rig_Response load_circle() {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_load_trajectory_tag;
    r.body.load_trajectory.shape = rig_TrajectoryShape_TRAJECTORY_CIRCLE;
    r.body.load_trajectory.radius = 10;  // 16 points at the default 4 mm spacing
    r.body.load_trajectory.dwell_ms = 100;
    return call(r);
  }
  static std::vector<rig_Vec3> points(size_t count, float first = 1) {
    std::vector<rig_Vec3> out;
    for (size_t i = 0; i < count; ++i) {
      const float v = first + float(i);
      out.push_back(rig_Vec3{v, v, v});
    }
    return out;
  }

  rig_Status status() { return simple(rig_Request_get_status_tag).body.status; }
  rig_Info info() { return simple(rig_Request_get_info_tag).body.info; }

  // Uploads a model image in 256-byte chunks and commits it.
  rig_Response upload(const Bytes& image) {
    rig_Request r = rig_Request_init_zero;
    r.which_body = rig_Request_model_begin_tag;
    r.body.model_begin.length = static_cast<uint32_t>(image.size());
    r.body.model_begin.crc32 = rig::crc32(image.data(), image.size());
    r.body.model_begin.model_id.size = 16;
    std::memcpy(r.body.model_begin.model_id.bytes, image.data() + 16, 16);
    const rig_Response begun = call(r);
    if (begun.error != rig_ErrorCode_OK) return begun;
    for (size_t offset = 0; offset < image.size(); offset += 256) {
      rig_Request c = rig_Request_init_zero;
      c.which_body = rig_Request_model_chunk_tag;
      const size_t n = std::min<size_t>(256, image.size() - offset);
      c.body.model_chunk.offset = static_cast<uint32_t>(offset);
      c.body.model_chunk.data.size = static_cast<pb_size_t>(n);
      std::memcpy(c.body.model_chunk.data.bytes, image.data() + offset, n);
      c.body.model_chunk.crc32 = rig::crc32(image.data() + offset, n);
      const rig_Response sent = call(c);
      if (sent.error != rig_ErrorCode_OK) return sent;
    }
    return simple(rig_Request_model_commit_tag);
  }

  static std::vector<const rig_BoardMessage*> of_kind(const std::vector<rig_BoardMessage>& messages,
                                                      pb_size_t kind) {
    std::vector<const rig_BoardMessage*> out;
    for (const auto& m : messages) {
      if (m.which_kind == kind) out.push_back(&m);
    }
    return out;
  }
  // The telemetry events in arrival order, as their oneof tags.
  static std::vector<pb_size_t> events(const std::vector<rig_BoardMessage>& messages) {
    std::vector<pb_size_t> out;
    for (const auto* m : of_kind(messages, rig_BoardMessage_telemetry_tag)) {
      out.push_back(m->kind.telemetry.which_event);
    }
    return out;
  }
  std::vector<int> first3() const {
    const auto o = p.dac.outputs();
    return {o[0], o[1], o[2]};
  }

  const Bytes identity = rig_test::build_image(rig_test::identity_spec());
  FakePorts p;
  std::unique_ptr<rig::Board> board;
  uint32_t seq = 0;
};

const Bytes kGetStatus = bytes_field(20, {});  // Request.get_status = {}
// A cause and the playback change it forces, in the order they are sent.
const std::vector<pb_size_t> kLinkLostThenIdle = {rig_Telemetry_link_lost_tag, rig_Telemetry_playback_tag};
const std::vector<pb_size_t> kFaultThenIdle = {rig_Telemetry_fault_raised_tag, rig_Telemetry_playback_tag};

// ------------------------------------------------------------------ seq, missing and empty bodies

TEST_F(EdgeTest, SeqZeroIsAnsweredLikeAnyOtherAndEchoedAsZero) {
  const auto messages = exchange(rig_test::frame(kGetStatus));  // no seq field: seq 0
  ASSERT_EQ(messages.size(), 1u);
  ASSERT_EQ(messages[0].which_kind, rig_BoardMessage_response_tag);
  EXPECT_EQ(messages[0].kind.response.seq, 0u);
  EXPECT_EQ(messages[0].kind.response.error, rig_ErrorCode_OK);
  EXPECT_EQ(messages[0].kind.response.which_body, rig_Response_status_tag);
}

TEST_F(EdgeTest, ARequestWithoutABodyIsUnsupportedYetKeepsTheLinkAlive) {
  ASSERT_EQ(set_digits({30, 30, 30}).error, rig_ErrorCode_OK);
  p.clock.now += 1500;
  const auto messages = exchange(rig_test::frame(varint_field(1, 5)));  // Request{seq: 5}
  ASSERT_EQ(messages.size(), 1u);
  EXPECT_EQ(messages[0].kind.response.seq, 5u);
  EXPECT_EQ(messages[0].kind.response.error, rig_ErrorCode_ERR_UNSUPPORTED);
  EXPECT_EQ(messages[0].kind.response.which_body, 0);
  run_for(1500);  // 3000 ms after set_digits, 1500 after the bodiless request: still alive
  EXPECT_EQ(first3(), (std::vector<int>{30, 30, 30}));
  run_for(501);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
}

TEST_F(EdgeTest, AnEmptyPayloadIsARequestWithSeqZeroAndNoBody) {
  const Bytes empty_payload = rig_test::frame({});  // only the CRC of nothing: 03 FF FF 00
  ASSERT_EQ(empty_payload, (Bytes{0x03, 0xFF, 0xFF, 0x00}));
  const auto messages = exchange(empty_payload);
  ASSERT_EQ(messages.size(), 1u);
  EXPECT_EQ(messages[0].kind.response.seq, 0u);
  EXPECT_EQ(messages[0].kind.response.error, rig_ErrorCode_ERR_UNSUPPORTED);
  EXPECT_TRUE(exchange({0x00, 0x00}).empty());  // a zero-length frame is no request at all
}

TEST_F(EdgeTest, EmptyBodiesMeanTheirFieldsDefaults) {
  ASSERT_EQ(set_digits({10, 20, 30}).error, rig_ErrorCode_OK);
  const rig_Response digits = simple(rig_Request_set_digits_tag);  // no digits: every channel 0
  EXPECT_EQ(digits.error, rig_ErrorCode_OK);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
  const rig_Response limits = simple(rig_Request_set_limits_tag);  // keeps every limit, the timeout
  ASSERT_EQ(limits.error, rig_ErrorCode_OK);
  EXPECT_EQ(limits.body.info.max_digit[0], 82u);
  EXPECT_EQ(limits.body.info.link_timeout_ms, 2000u);
  const rig_Response target = simple(rig_Request_set_target_tag);  // the target (0, 0, 0) mm
  ASSERT_EQ(target.error, rig_ErrorCode_OK);
  EXPECT_EQ(target.body.target.digits[0], 0u);
  EXPECT_EQ(simple(rig_Request_load_trajectory_tag).error, rig_ErrorCode_ERR_INVALID);  // no waypoints
  EXPECT_EQ(simple(rig_Request_model_begin_tag).error, rig_ErrorCode_ERR_INVALID);  // no 16-byte id
  const rig_Response chunk = simple(rig_Request_model_chunk_tag);  // no upload begun
  EXPECT_EQ(chunk.error, rig_ErrorCode_ERR_MODEL_REJECTED);
  EXPECT_EQ(chunk.model_check, rig_ModelCheck_MODEL_CHECK_INCOMPLETE);
  EXPECT_EQ(simple(rig_Request_model_commit_tag).model_check, rig_ModelCheck_MODEL_CHECK_INCOMPLETE);
}

// ------------------------------------------------------------------ unknown fields, repeated bodies

TEST_F(EdgeTest, UnknownFieldsBesideAKnownBodyAreSkipped) {
  // Field 45 (free for later use) in every wire type nanopb can skip, before and after the body.
  const Bytes unknown = concat({varint_field(45, 1), bytes_field(45, {0xAB, 0xCD}),
                                tag(45, 5), Bytes{1, 2, 3, 4}, tag(45, 1), Bytes(8, 7)});
  auto messages = exchange(rig_test::frame(concat({varint_field(1, 9), unknown, kGetStatus, unknown})));
  ASSERT_EQ(messages.size(), 1u);
  EXPECT_EQ(messages[0].kind.response.seq, 9u);
  EXPECT_EQ(messages[0].kind.response.error, rig_ErrorCode_OK);
  EXPECT_EQ(messages[0].kind.response.which_body, rig_Response_status_tag);

  // Inside a body too: SetDigits{digits: [10, 20, 30], field 7: 1}.
  const Bytes set_digits_body = concat({bytes_field(1, {10, 20, 30}), varint_field(7, 1)});
  messages = exchange(rig_test::frame(concat({varint_field(1, 10), bytes_field(11, set_digits_body)})));
  ASSERT_EQ(messages.size(), 1u);
  EXPECT_EQ(messages[0].kind.response.error, rig_ErrorCode_OK);
  EXPECT_EQ(first3(), (std::vector<int>{10, 20, 30}));

  // An unknown body beside a known one is skipped as well: the known one is answered.
  messages = exchange(rig_test::frame(concat({varint_field(1, 11), bytes_field(45, {}), kGetStatus})));
  EXPECT_EQ(messages.at(0).kind.response.which_body, rig_Response_status_tag);
}

TEST_F(EdgeTest, OfTwoBodiesInOneRequestTheLastIsAnswered) {
  // get_info then get_status, as protobuf reads a oneof set twice: the last one wins.
  const auto messages =
      exchange(rig_test::frame(concat({varint_field(1, 12), bytes_field(10, {}), kGetStatus})));
  ASSERT_EQ(messages.size(), 1u);
  EXPECT_EQ(messages[0].kind.response.which_body, rig_Response_status_tag);
}

// ------------------------------------------------------------------ limits

TEST_F(EdgeTest, AZeroLimitHoldsItsChannelAtZero) {
  ASSERT_EQ(set_digits({40, 40, 40}).error, rig_ErrorCode_OK);
  const rig_Response limited = set_limits({0});  // channel 0 only; the others keep 82
  ASSERT_EQ(limited.error, rig_ErrorCode_OK);
  EXPECT_EQ(limited.body.info.max_digit[0], 0u);
  EXPECT_EQ(limited.body.info.max_digit[1], 82u);
  EXPECT_EQ(first3(), (std::vector<int>{0, 40, 40}));  // lowered at once
  const rig_Response digits = set_digits({40, 40, 40});
  EXPECT_TRUE(digits.body.digits.clamped);
  EXPECT_EQ(first3(), (std::vector<int>{0, 40, 40}));
  const rig_Response target = set_target(20, 30, 40);
  EXPECT_TRUE(target.body.target.clamped);
  EXPECT_EQ(first3(), (std::vector<int>{0, 30, 40}));

  // A model trained above 0 on that channel is refused until the limit is raised again.
  rig_test::ImageSpec spec = rig_test::identity_spec();
  spec.upper = {82, 82, 82};
  spec.id[0] = 0xC3;
  const Bytes image = rig_test::build_image(spec);
  const rig_Response refused = upload(image);
  EXPECT_EQ(refused.error, rig_ErrorCode_ERR_MODEL_REJECTED);
  EXPECT_EQ(refused.model_check, rig_ModelCheck_MODEL_CHECK_LIMITS);
  ASSERT_EQ(set_limits({82}).error, rig_ErrorCode_OK);
  EXPECT_EQ(upload(image).error, rig_ErrorCode_OK);
}

// ------------------------------------------------------------------ play while playing

TEST_F(EdgeTest, PlayWhilePlayingChangesNothingAndSendsNoTelemetry) {
  ASSERT_EQ(load({points(2, 10), false, 100}).error, rig_ErrorCode_OK);
  const uint32_t started = p.clock.now;
  rig_Request play = rig_Request_init_zero;
  play.which_body = rig_Request_play_tag;
  play.seq = 500;
  ASSERT_EQ(events(exchange(rig_test::request_frame(play))),
            (std::vector<pb_size_t>{rig_Telemetry_playback_tag, rig_Telemetry_point_reached_tag}));
  run_for(60);
  play.seq = 501;
  const auto again = exchange(rig_test::request_frame(play));
  ASSERT_EQ(again.size(), 1u);  // the answer only: no playback change, no point commanded again
  EXPECT_EQ(again[0].kind.response.error, rig_ErrorCode_OK);
  EXPECT_EQ(again[0].kind.response.body.status.playback, rig_PlaybackState_PLAYBACK_PLAYING);
  EXPECT_EQ(again[0].kind.response.body.status.point_index, 0u);
  // The dwell was not restarted: point 1 comes 100 ms after the first play, not after the second.
  const auto next = run_for(40);
  const auto reached = of_kind(next, rig_BoardMessage_telemetry_tag);
  ASSERT_EQ(reached.size(), 1u);
  EXPECT_EQ(reached[0]->kind.telemetry.event.point_reached.index, 1u);
  EXPECT_EQ(reached[0]->kind.telemetry.uptime_ms, started + 100);
}

TEST_F(EdgeTest, PlayResumesAPauseWithoutRecommandingAndRestartsAFinishedRun) {
  ASSERT_EQ(load({points(2, 10), false, 100}).error, rig_ErrorCode_OK);
  simple(rig_Request_play_tag);
  run_for(30);
  simple(rig_Request_pause_tag);
  run_for(500);
  rig_Request play = rig_Request_init_zero;
  play.which_body = rig_Request_play_tag;
  play.seq = 600;
  EXPECT_EQ(events(exchange(rig_test::request_frame(play))),
            (std::vector<pb_size_t>{rig_Telemetry_playback_tag}));  // resumed: the held point stays
  const auto rest = run_for(200);  // 70 ms of dwell left, then point 1, then done
  EXPECT_EQ(events(rest),
            (std::vector<pb_size_t>{rig_Telemetry_point_reached_tag, rig_Telemetry_playback_tag}));
  EXPECT_EQ(status().playback, rig_PlaybackState_PLAYBACK_DONE);
  play.seq = 601;
  const auto restarted = exchange(rig_test::request_frame(play));
  const auto telemetry = of_kind(restarted, rig_BoardMessage_telemetry_tag);
  ASSERT_EQ(telemetry.size(), 2u);
  EXPECT_EQ(telemetry[1]->kind.telemetry.event.point_reached.index, 0u);  // from the start again
}

// ------------------------------------------------------------------ append rules

TEST_F(EdgeTest, EveryChunkSetsDwellLoopsAndStandaloneAndTheLastWins) {
  ASSERT_EQ(load({points(2, 10), false, 100, 3, true}).error, rig_ErrorCode_OK);
  const rig_Response appended = load({points(1, 30), true, 200, 1, false});
  ASSERT_EQ(appended.error, rig_ErrorCode_OK);
  EXPECT_EQ(appended.body.status.point_count, 3u);
  EXPECT_FALSE(appended.body.status.standalone);
  simple(rig_Request_play_tag);
  std::vector<uint32_t> stamps;
  const auto messages = run_for(1000);
  for (const auto* m : of_kind(messages, rig_BoardMessage_telemetry_tag)) {
    stamps.push_back(m->kind.telemetry.uptime_ms);
  }
  // points 1 and 2 after 200 ms each, then done after one pass (loops 1, not 3)
  ASSERT_EQ(stamps.size(), 3u);
  EXPECT_EQ(stamps[1] - stamps[0], 200u);
  EXPECT_EQ(stamps[2] - stamps[1], 200u);
  EXPECT_EQ(status().playback, rig_PlaybackState_PLAYBACK_DONE);
  EXPECT_EQ(load({points(1, 40), true, 100, 0, true}).body.status.standalone, true);  // and back
}

TEST_F(EdgeTest, TheStoreKeepsTheListAsOfTheLastStartAtBootChunk) {
  // start_at_boot on the first chunk only: the plain append neither removes nor extends it.
  ASSERT_EQ(load({points(2, 10), false, 100, 0, false, true}).error, rig_ErrorCode_OK);
  ASSERT_EQ(load({points(1, 30), true, 300}).error, rig_ErrorCode_OK);
  rig_Info stored = info();
  ASSERT_TRUE(stored.boot_trajectory.present);
  EXPECT_EQ(stored.boot_trajectory.point_count, 2u);
  EXPECT_EQ(stored.boot_trajectory.dwell_ms, 100u);
  EXPECT_EQ(status().point_count, 3u);  // what is loaded now

  // start_at_boot on the last chunk: the whole list, with that chunk's settings.
  ASSERT_EQ(load({points(2, 10), false, 100}).error, rig_ErrorCode_OK);
  const int writes = p.flash.writes;
  ASSERT_EQ(load({points(1, 30), true, 300, 2, false, true}).error, rig_ErrorCode_OK);
  EXPECT_GT(p.flash.writes, writes);  // every start_at_boot chunk rewrites the stored list
  stored = info();
  EXPECT_EQ(stored.boot_trajectory.point_count, 3u);
  EXPECT_EQ(stored.boot_trajectory.dwell_ms, 300u);
  EXPECT_EQ(stored.boot_trajectory.loops, 2u);
  p.clock.now = 0;
  start();  // a reset plays the stored list standalone
  EXPECT_EQ(first3(), (std::vector<int>{10, 10, 10}));
  EXPECT_EQ(status().point_count, 3u);
  EXPECT_TRUE(status().standalone);
}

TEST_F(EdgeTest, AppendStartsAnewAfterAShapeButExtendsAnyEarlierList) {
  ASSERT_EQ(load_circle().body.status.point_count, 16u);
  EXPECT_EQ(load({points(2), true}).body.status.point_count, 2u);  // a shape is not extended
  EXPECT_EQ(load({points(3), true}).body.status.point_count, 5u);
  // A new session whose first chunk says append extends whatever list the board holds.
  EXPECT_EQ(load({points(1), true}).body.status.point_count, 6u);
  EXPECT_EQ(load({points(1), false}).body.status.point_count, 1u);  // a first chunk must not append
}

TEST_F(EdgeTest, AnAppendBeyondTheCapacityIsRefusedWhole) {
  ASSERT_EQ(load({points(16), false}).error, rig_ErrorCode_OK);
  for (int chunk = 1; chunk < 16; ++chunk) ASSERT_EQ(load({points(16), true}).error, rig_ErrorCode_OK);
  ASSERT_EQ(status().point_count, rig::kMaxWaypoints);
  EXPECT_EQ(load({points(1), true, 999}).error, rig_ErrorCode_ERR_INVALID);
  EXPECT_EQ(status().point_count, rig::kMaxWaypoints);
}

TEST_F(EdgeTest, AnEmptyAppendIsInvalidAndChangesNeitherListNorSettings) {
  ASSERT_EQ(load({points(2, 10), false, 100, 0, true}).error, rig_ErrorCode_OK);
  EXPECT_EQ(load({{}, true, 999, 5, false}).error, rig_ErrorCode_ERR_INVALID);
  const rig_Status s = status();
  EXPECT_EQ(s.point_count, 2u);
  EXPECT_TRUE(s.standalone);
  simple(rig_Request_play_tag);
  const auto messages = run_for(300);
  EXPECT_EQ(events(messages),  // still 100 ms per point, one pass
            (std::vector<pb_size_t>{rig_Telemetry_point_reached_tag, rig_Telemetry_playback_tag}));
}

// ------------------------------------------------------------------ frames glued onto garbage

TEST_F(EdgeTest, AValidFrameGluedOntoAnOversizeRunIsLost) {
  rig_Request r = rig_Request_init_zero;
  r.seq = 77;
  r.which_body = rig_Request_get_status_tag;
  const Bytes request = rig_test::request_frame(r);
  const Bytes run(rig::kMaxEncodedFrame + 12, 0x41);
  auto messages = exchange(concat({run, request}));
  ASSERT_EQ(messages.size(), 1u);  // one error for the whole run; the request inside it is gone
  EXPECT_EQ(messages[0].which_kind, rig_BoardMessage_frame_error_tag);
  EXPECT_EQ(messages[0].kind.frame_error.error, rig_ErrorCode_ERR_OVERSIZE);
  EXPECT_EQ(messages[0].kind.frame_error.seq, 0u);

  // Shorter garbage glued on spoils the frame just the same (one CRC or decode error).
  messages = exchange(concat({Bytes{0x13, 0x37}, request}));
  ASSERT_EQ(messages.size(), 1u);
  EXPECT_EQ(messages[0].which_kind, rig_BoardMessage_frame_error_tag);

  // A 0x00 in front of the frame ends the garbage first: the frame is answered.
  messages = exchange(concat({run, Bytes{0x00}, request}));
  ASSERT_EQ(messages.size(), 2u);
  EXPECT_EQ(messages[0].kind.frame_error.error, rig_ErrorCode_ERR_OVERSIZE);
  EXPECT_EQ(messages[1].kind.response.seq, 77u);
}

// ------------------------------------------------------------------ nanopb's strictness

TEST_F(EdgeTest, NanopbRefusesWhatProtobufWouldParse) {
  set_digits({9, 9, 9});
  struct Case {
    const char* what;
    Bytes payload;
    uint32_t reported_seq;  // FrameError.seq: the seq read before the error, else 0
  };
  const Case cases[] = {
      {"seq as fixed32 (wrong wire type)", concat({tag(1, 5), Bytes{7, 0, 0, 0}, kGetStatus}), 0},
      {"seq over 32 bits", concat({varint_field(1, (uint64_t{1} << 32) + 7), kGetStatus}), 7},
      {"a digit over 32 bits",
       concat({varint_field(1, 21), bytes_field(11, varint_field(1, (uint64_t{1} << 32) + 5))}), 21},
      {"a bool over 32 bits",
       concat({varint_field(1, 22),
               bytes_field(16, concat({bytes_field(8, {}), varint_field(13, uint64_t{1} << 32)}))}), 22},
      {"nine digits", concat({varint_field(1, 23), bytes_field(11, bytes_field(1, Bytes(9, 1)))}), 23},
      {"17 waypoints", concat({varint_field(1, 28), bytes_field(16, [] {
         Bytes chunk;
         for (int i = 0; i < 17; ++i) chunk = concat({chunk, bytes_field(8, {})});
         return chunk;
       }())}), 28},
      {"a 17-byte model id",
       concat({varint_field(1, 24), bytes_field(30, bytes_field(3, Bytes(17, 1)))}), 24},
      {"a 257-byte chunk", concat({varint_field(1, 25), bytes_field(31, bytes_field(2, Bytes(257, 1)))}), 25},
      {"a float as a varint", concat({varint_field(1, 26), bytes_field(12, varint_field(1, 5))}), 26},
      {"an unknown group", concat({varint_field(1, 27), tag(45, 3), tag(45, 4), kGetStatus}), 27},
  };
  for (const Case& c : cases) {
    const auto messages = exchange(rig_test::frame(c.payload));
    ASSERT_EQ(messages.size(), 1u) << c.what;
    ASSERT_EQ(messages[0].which_kind, rig_BoardMessage_frame_error_tag) << c.what;
    EXPECT_EQ(messages[0].kind.frame_error.error, rig_ErrorCode_ERR_DECODE) << c.what;
    EXPECT_EQ(messages[0].kind.frame_error.seq, c.reported_seq) << c.what;
    simple(rig_Request_heartbeat_tag);  // a good frame between: stay below the bad-frame fault
  }
  EXPECT_EQ(first3(), (std::vector<int>{9, 9, 9}));

  // What nanopb accepts like protobuf: a bool of 2 is true, unpacked repeated digits, a scalar
  // given twice (the last wins).
  const Bytes lenient_load = concat({bytes_field(8, concat({tag(1, 5), Bytes{0, 0, 0x80, 0x3F}})),  // x = 1
                                     varint_field(10, 100), varint_field(13, 2)});
  auto messages = exchange(rig_test::frame(concat({varint_field(1, 30), bytes_field(16, lenient_load)})));
  ASSERT_EQ(messages.at(0).kind.response.error, rig_ErrorCode_OK);
  EXPECT_TRUE(messages[0].kind.response.body.status.standalone);
  const Bytes unpacked = concat({varint_field(1, 11), varint_field(1, 12), varint_field(1, 13)});
  messages = exchange(
      rig_test::frame(concat({varint_field(1, 31), varint_field(1, 32), bytes_field(11, unpacked)})));
  ASSERT_EQ(messages.at(0).kind.response.error, rig_ErrorCode_OK);
  EXPECT_EQ(messages[0].kind.response.seq, 32u);
  EXPECT_EQ(first3(), (std::vector<int>{11, 12, 13}));
}

// ------------------------------------------------------------------ telemetry order: cause first

TEST_F(EdgeTest, LinkLossIsReportedBeforeThePlaybackItStops) {
  ASSERT_EQ(load({points(2, 10), false, 10000}).error, rig_ErrorCode_OK);
  simple(rig_Request_play_tag);
  const auto messages = run_for(2001);
  EXPECT_EQ(events(messages), kLinkLostThenIdle);
  EXPECT_EQ(of_kind(messages, rig_BoardMessage_telemetry_tag).back()->kind.telemetry.event.playback,
            rig_PlaybackState_PLAYBACK_IDLE);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
}

TEST_F(EdgeTest, AFaultIsReportedBeforeThePlaybackItStops) {
  ASSERT_EQ(load({points(2, 10), false, 10000}).error, rig_ErrorCode_OK);
  simple(rig_Request_play_tag);
  rig_Request estop = rig_Request_init_zero;
  estop.seq = 700;
  estop.which_body = rig_Request_estop_tag;
  auto messages = exchange(rig_test::request_frame(estop));
  ASSERT_EQ(messages.at(0).which_kind, rig_BoardMessage_response_tag);  // the answer, then its telemetry
  EXPECT_EQ(events(messages), kFaultThenIdle);
  simple(rig_Request_clear_fault_tag);

  // The e-stop input, and a run of bad frames, in the same order.
  simple(rig_Request_play_tag);
  p.estop.level = true;
  EXPECT_EQ(events(run_for(rig::kDefaultEstopDebounceMs + 1)), kFaultThenIdle);
  p.estop.level = false;
  run_for(rig::kDefaultEstopDebounceMs + 1);
  simple(rig_Request_clear_fault_tag);
  simple(rig_Request_play_tag);
  Bytes burst;
  for (uint32_t i = 0; i < rig::kBadFramesToFault; ++i) {
    const Bytes bad = {0x05, 0x41, 0x42, 0x43, 0x44, 0x00};  // CRC mismatch
    burst.insert(burst.end(), bad.begin(), bad.end());
  }
  messages = exchange(burst);
  EXPECT_EQ(of_kind(messages, rig_BoardMessage_frame_error_tag).size(), rig::kBadFramesToFault);
  EXPECT_EQ(events(messages), kFaultThenIdle);
  EXPECT_EQ(messages.back().which_kind, rig_BoardMessage_telemetry_tag);
}

TEST_F(EdgeTest, LinkLossWhileFaultedIsReportedOncePerSilence) {
  set_digits({20, 20, 20});
  simple(rig_Request_estop_tag);
  EXPECT_EQ(events(run_for(2001)), (std::vector<pb_size_t>{rig_Telemetry_link_lost_tag}));
  EXPECT_TRUE(events(run_for(5000)).empty());  // once: the next request re-arms the supervision
  rig_Status s = status();
  EXPECT_EQ(s.fault, rig_FaultCause_FAULT_ESTOP);
  EXPECT_TRUE(s.link_lost);
  s = simple(rig_Request_clear_fault_tag).body.status;  // clears both
  EXPECT_EQ(s.fault, rig_FaultCause_FAULT_NONE);
  EXPECT_FALSE(s.link_lost);
  EXPECT_EQ(events(run_for(2001)), (std::vector<pb_size_t>{rig_Telemetry_link_lost_tag}));
}

TEST_F(EdgeTest, AfterAStandalonePlaybackTheLinkTimeoutStartsAgain) {
  ASSERT_EQ(load({points(1, 10), false, 5000, 0, true}).error, rig_ErrorCode_OK);
  simple(rig_Request_play_tag);
  EXPECT_EQ(events(run_for(5000)), (std::vector<pb_size_t>{rig_Telemetry_playback_tag}));  // done
  EXPECT_TRUE(events(run_for(2000)).empty());  // silent for the whole playback, yet not lost yet
  EXPECT_EQ(events(run_for(1)), (std::vector<pb_size_t>{rig_Telemetry_link_lost_tag}));
}

// ------------------------------------------------------------------ partial frames, clock wrap

TEST_F(EdgeTest, APartialFrameWaitsForeverAndIsNoLinkActivity) {
  rig_Request r = rig_Request_init_zero;
  r.seq = 800;
  r.which_body = rig_Request_set_digits_tag;
  r.body.set_digits.digits_count = 3;
  r.body.set_digits.digits[0] = r.body.set_digits.digits[1] = r.body.set_digits.digits[2] = 25;
  const Bytes whole = rig_test::request_frame(r);
  const Bytes head(whole.begin(), whole.begin() + 4), tail(whole.begin() + 4, whole.end());

  // No host has spoken yet (no link supervision): ten hours pass between the two halves.
  EXPECT_TRUE(exchange(head).empty());
  for (int minute = 0; minute < 600; ++minute) {
    p.clock.now += 60000;
    board->poll();
  }
  auto messages = exchange(tail);
  ASSERT_EQ(messages.size(), 1u);
  EXPECT_EQ(messages[0].kind.response.seq, 800u);
  EXPECT_EQ(first3(), (std::vector<int>{25, 25, 25}));

  // Once the host has spoken, half a frame is silence: the link is lost, the frame still waits.
  EXPECT_TRUE(exchange(head).empty());
  EXPECT_EQ(events(run_for(2001)), (std::vector<pb_size_t>{rig_Telemetry_link_lost_tag}));
  messages = exchange(tail);
  EXPECT_EQ(messages.at(0).kind.response.seq, 800u);

  // A writer that starts over without a 0x00 loses its new frame to the old half.
  exchange(head);
  messages = exchange(whole);
  ASSERT_EQ(messages.size(), 1u);
  EXPECT_EQ(messages[0].which_kind, rig_BoardMessage_frame_error_tag);
  exchange(head);
  messages = exchange(concat({Bytes{0x00}, whole}));  // the client's flush: a bad frame, then ours
  ASSERT_EQ(messages.size(), 2u);
  EXPECT_EQ(messages[1].kind.response.seq, 800u);
}

TEST_F(EdgeTest, UptimeWrapsAndEveryTimerRunsAcrossTheWrap) {
  p.clock.now = 0xFFFFFFFFu - 999;
  start();
  EXPECT_EQ(status().uptime_ms, 0xFFFFFFFFu - 999);
  ASSERT_EQ(set_digits({30, 30, 30}).error, rig_ErrorCode_OK);
  EXPECT_TRUE(events(run_for(2000)).empty());  // across the wrap: exactly the 2000 ms timeout
  EXPECT_EQ(first3(), (std::vector<int>{30, 30, 30}));
  const auto lost = run_for(1);
  ASSERT_EQ(events(lost), (std::vector<pb_size_t>{rig_Telemetry_link_lost_tag}));
  EXPECT_EQ(of_kind(lost, rig_BoardMessage_telemetry_tag)[0]->kind.telemetry.uptime_ms, 1001u);
  EXPECT_EQ(status().uptime_ms, 1001u);

  // The e-stop debounce across the wrap.
  p.clock.now = 0xFFFFFFFFu - 4;
  simple(rig_Request_clear_fault_tag);
  p.estop.level = true;
  board->poll();
  EXPECT_TRUE(events(run_for(rig::kDefaultEstopDebounceMs - 1)).empty());
  EXPECT_EQ(events(run_for(1)), (std::vector<pb_size_t>{rig_Telemetry_fault_raised_tag}));
}

// ------------------------------------------------------------------ several writers on one link

TEST_F(EdgeTest, InterleavedWritersLoseBothFramesAndChangeNothing) {
  rig_Request a = rig_Request_init_zero;
  a.seq = 1;
  a.which_body = rig_Request_set_digits_tag;
  a.body.set_digits.digits_count = 3;
  a.body.set_digits.digits[0] = a.body.set_digits.digits[1] = a.body.set_digits.digits[2] = 10;
  rig_Request b = a;
  b.seq = 2;
  b.body.set_digits.digits[0] = b.body.set_digits.digits[1] = b.body.set_digits.digits[2] = 20;
  const Bytes fa = rig_test::request_frame(a), fb = rig_test::request_frame(b);
  const size_t events_before = p.dac.events.size();
  // Writer A's first bytes, all of writer B's frame, then the rest of A's.
  const auto messages =
      exchange(concat({Bytes(fa.begin(), fa.begin() + 3), fb, Bytes(fa.begin() + 3, fa.end())}));
  ASSERT_EQ(messages.size(), 2u);
  EXPECT_EQ(messages[0].which_kind, rig_BoardMessage_frame_error_tag);
  EXPECT_EQ(messages[1].which_kind, rig_BoardMessage_frame_error_tag);
  EXPECT_EQ(p.dac.events.size(), events_before);

  // Whole frames from two writers are answered in arrival order, each under its own seq; the
  // board keeps no notion of who sent what (the same seq twice is answered twice).
  const auto both = exchange(concat({fa, fb, fb}));
  ASSERT_EQ(both.size(), 3u);
  EXPECT_EQ(both[0].kind.response.seq, 1u);
  EXPECT_EQ(both[1].kind.response.seq, 2u);
  EXPECT_EQ(both[2].kind.response.seq, 2u);
  EXPECT_EQ(first3(), (std::vector<int>{20, 20, 20}));
}

// ------------------------------------------------------------------ boot and the store

TEST_F(EdgeTest, AnEstopHeldAtBootStartsNoBootTrajectory) {
  ASSERT_EQ(load({points(2, 10), false, 100, 0, false, true}).error, rig_ErrorCode_OK);
  p.estop.level = true;
  p.dac.events.clear();
  start();
  EXPECT_EQ(p.dac.outputs(), std::vector<int>(8, 0));  // nothing but the boot's zeros
  rig_Status s = status();
  EXPECT_EQ(s.fault, rig_FaultCause_FAULT_ESTOP);
  EXPECT_TRUE(s.estop_input);
  EXPECT_EQ(s.playback, rig_PlaybackState_PLAYBACK_IDLE);
  EXPECT_EQ(s.point_count, 2u);  // loaded, waiting for Play
  EXPECT_EQ(simple(rig_Request_clear_fault_tag).error, rig_ErrorCode_ERR_FAULT);
  p.estop.level = false;
  run_for(rig::kDefaultEstopDebounceMs + 1);
  EXPECT_EQ(simple(rig_Request_clear_fault_tag).error, rig_ErrorCode_OK);
  EXPECT_EQ(simple(rig_Request_play_tag).error, rig_ErrorCode_OK);
  EXPECT_EQ(first3(), (std::vector<int>{10, 10, 10}));
}

TEST_F(EdgeTest, APowerCutWhileSavingABootTrajectoryNeverLeavesATornOne) {
  // 2 waypoints: a blob in the first page only. 40 waypoints: three pages, written last page first.
  const auto load40 = [&](float first, bool boot) {
    load({points(16, first), false});
    load({points(16, first + 16), true});
    return load({points(8, first + 32), true, 100, 0, false, boot});
  };
  ASSERT_EQ(load({points(2, 10), false, 100, 0, false, true}).error, rig_ErrorCode_OK);
  p.flash.fail_after = 2;  // the power goes before the header page of the new one
  const rig_Response cut = load40(1, true);
  EXPECT_EQ(cut.error, rig_ErrorCode_ERR_STORAGE);
  EXPECT_EQ(status().point_count, 40u);  // loaded in RAM all the same, only not stored
  p.flash.fail_after = -1;
  p.clock.now = 0;
  start();
  EXPECT_EQ(status().point_count, 2u);  // the old one: none of its pages had been rewritten
  EXPECT_EQ(first3(), (std::vector<int>{10, 10, 10}));

  // Over a stored 40-point list the new one goes to the other record: a cut anywhere leaves
  // the stored list whole (protocol 1 lost it here).
  simple(rig_Request_stop_tag);
  ASSERT_EQ(load40(1, true).error, rig_ErrorCode_OK);
  p.flash.fail_after = 1;
  EXPECT_EQ(load40(100, true).error, rig_ErrorCode_ERR_STORAGE);
  p.flash.fail_after = -1;
  p.dac.events.clear();
  start();
  EXPECT_TRUE(info().boot_trajectory.present);
  EXPECT_EQ(status().point_count, 40u);  // the old list, not a mix of the two
  EXPECT_EQ(first3(), (std::vector<int>{1, 1, 1}));
}

// ------------------------------------------------------------------ the link-timeout lease

TEST_F(EdgeTest, ALeaseIsTheTimeoutInForceUntilTheFirstLinkLossThenTheConfiguredOneReturns) {
  const rig_Info leased = lease(10000).body.info;
  EXPECT_EQ(leased.link_timeout_ms, 10000u);
  EXPECT_EQ(leased.configured_link_timeout_ms, rig::kDefaultLinkTimeoutMs);
  EXPECT_TRUE(leased.link_timeout_leased);
  set_digits({20, 20, 20});
  EXPECT_TRUE(events(run_for(9999)).empty());  // the default 2000 ms passed long ago
  EXPECT_EQ(events(run_for(2)), (std::vector<pb_size_t>{rig_Telemetry_link_lost_tag}));
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
  const rig_Status after = status();
  EXPECT_FALSE(after.link_timeout_leased);
  EXPECT_EQ(after.link_timeout_ms, rig::kDefaultLinkTimeoutMs);
  EXPECT_EQ(after.lease_end, rig_LeaseEnd_LEASE_END_LINK_LOSS);
  // The next host is back on the configured timeout.
  set_digits({20, 20, 20});
  EXPECT_EQ(events(run_for(2001)), (std::vector<pb_size_t>{rig_Telemetry_link_lost_tag}));
}

TEST_F(EdgeTest, TheHostEndsALeaseAndANewOneReplacesTheOneInForce) {
  lease(10000);
  EXPECT_EQ(lease(20000).body.info.link_timeout_ms, 20000u);  // replaced, not ended
  EXPECT_EQ(status().lease_end, rig_LeaseEnd_LEASE_END_NONE);
  const rig_Info ended = lease(0, true).body.info;
  EXPECT_FALSE(ended.link_timeout_leased);
  EXPECT_EQ(ended.link_timeout_ms, rig::kDefaultLinkTimeoutMs);
  EXPECT_EQ(status().lease_end, rig_LeaseEnd_LEASE_END_HOST);
  EXPECT_EQ(lease(0, true).error, rig_ErrorCode_OK);  // no lease: nothing to end, no error
  EXPECT_EQ(status().lease_end, rig_LeaseEnd_LEASE_END_HOST);
}

TEST_F(EdgeTest, TheConfiguredTimeoutChangesUnderALeaseAndReturnsWhenItEnds) {
  lease(10000, false, 3000);  // both in one request: configured 3000, leased 10000
  rig_Status s = status();
  EXPECT_EQ(s.link_timeout_ms, 10000u);
  EXPECT_EQ(s.configured_link_timeout_ms, 3000u);
  set_limits({}, 4000);  // a plain link_timeout_ms sets the configured one, the lease stays
  s = status();
  EXPECT_EQ(s.link_timeout_ms, 10000u);
  EXPECT_EQ(s.configured_link_timeout_ms, 4000u);
  lease(0, true);
  EXPECT_EQ(status().link_timeout_ms, 4000u);
}

TEST_F(EdgeTest, ABadLeaseIsInvalidAndChangesNothing) {
  lease(10000);
  for (const uint32_t bad : {rig::kMinLinkTimeoutMs - 1, rig::kMaxLinkTimeoutMs + 1}) {
    EXPECT_EQ(lease(bad).error, rig_ErrorCode_ERR_INVALID) << bad;
  }
  EXPECT_EQ(lease(5000, true).error, rig_ErrorCode_ERR_INVALID);  // take and end at once
  const rig_Status s = status();
  EXPECT_TRUE(s.link_timeout_leased);
  EXPECT_EQ(s.link_timeout_ms, 10000u);
  EXPECT_EQ(s.lease_end, rig_LeaseEnd_LEASE_END_NONE);
}

TEST_F(EdgeTest, TheEndOfAStandalonePlaybackEndsTheLeaseItRanUnder) {
  lease(10000);
  ASSERT_EQ(load({points(2, 10), false, 1000, 0, true}).error, rig_ErrorCode_OK);
  simple(rig_Request_play_tag);
  run_for(1000);
  EXPECT_TRUE(status().link_timeout_leased);  // playing: the lease holds
  EXPECT_EQ(events(run_for(1000)), (std::vector<pb_size_t>{rig_Telemetry_playback_tag}));  // done
  rig_Status s = status();
  EXPECT_FALSE(s.link_timeout_leased);
  EXPECT_EQ(s.lease_end, rig_LeaseEnd_LEASE_END_PLAYBACK);
  EXPECT_EQ(s.link_timeout_ms, rig::kDefaultLinkTimeoutMs);
  // A host killed during the playback: the configured timeout counts from its end.
  EXPECT_TRUE(events(run_for(2000)).empty());
  EXPECT_EQ(events(run_for(1)), (std::vector<pb_size_t>{rig_Telemetry_link_lost_tag}));

  // Taken during a standalone playback, stopped by stop, vent or an e-stop: ended as well.
  for (const pb_size_t stopper : {rig_Request_stop_tag, rig_Request_vent_tag, rig_Request_estop_tag}) {
    simple(rig_Request_clear_fault_tag);
    simple(rig_Request_play_tag);
    lease(10000);
    simple(stopper);
    s = status();
    EXPECT_FALSE(s.link_timeout_leased) << stopper;
    EXPECT_EQ(s.lease_end, rig_LeaseEnd_LEASE_END_PLAYBACK) << stopper;
  }
}

TEST_F(EdgeTest, AHostedPlaybackOrAPauseDoesNotEndALease) {
  simple(rig_Request_clear_fault_tag);
  lease(10000);
  ASSERT_EQ(load({points(2, 10), false, 100}).error, rig_ErrorCode_OK);  // hosted
  simple(rig_Request_play_tag);
  run_for(250);  // done
  EXPECT_EQ(status().playback, rig_PlaybackState_PLAYBACK_DONE);
  EXPECT_TRUE(status().link_timeout_leased);
  ASSERT_EQ(load({points(2, 10), false, 1000, 0, true}).error, rig_ErrorCode_OK);
  simple(rig_Request_play_tag);
  simple(rig_Request_pause_tag);
  EXPECT_TRUE(status().link_timeout_leased);
}

TEST_F(EdgeTest, AResetEndsALease) {
  lease(10000);
  start();
  const rig_Info fresh = info();
  EXPECT_FALSE(fresh.link_timeout_leased);
  EXPECT_EQ(fresh.link_timeout_ms, rig::kDefaultLinkTimeoutMs);
  EXPECT_EQ(fresh.configured_link_timeout_ms, rig::kDefaultLinkTimeoutMs);
  EXPECT_EQ(status().lease_end, rig_LeaseEnd_LEASE_END_NONE);
}

}  // namespace
