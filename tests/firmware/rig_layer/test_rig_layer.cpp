// The rig layer on its own, without the wire: this file is compiled with the core's headers but
// without the generated rig.pb.h on its include path (firmware/CMakeLists.txt, rig_layer_tests),
// so rig/rig.hpp and every header it includes must stay free of the wire types, or the build
// fails here. (No __has_include guard: GCC 12 then skips a later missing #include silently.) The tests
// drive the layer through its operations and watch the events it reports, as the protocol layer
// does: refusals change nothing, causes are reported before their effects, the model upload runs
// through the ModelUploader.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "model_image_builder.hpp"
#include "port_fakes.hpp"
#include "rig/crc32.hpp"
#include "rig/rig.hpp"

namespace {

// Every event, in order, as one line each.
class RecordedEvents final : public rig::RigEvents {
 public:
  void fault_raised(rig::Fault cause, uint32_t) override { lines.push_back("fault " + std::to_string(int(cause))); }
  void link_lost(uint32_t) override { lines.push_back("link lost"); }
  void playback_changed(rig::PlaybackState state, uint32_t) override {
    lines.push_back("playback " + std::to_string(int(state)));
  }
  void point_commanded(const rig::PointCommand& point, uint32_t) override {
    lines.push_back("point " + std::to_string(point.index));
    points.push_back(point);
  }
  std::vector<std::string> lines;
  std::vector<rig::PointCommand> points;
};

class RigLayerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    p.clock.now = 1000;
    rig.begin();
  }

  std::vector<int> first3() const {
    const std::vector<int> o = p.dac.outputs();
    return {o[0], o[1], o[2]};
  }

  rig_test::FakePorts p;
  RecordedEvents events;
  std::vector<uint8_t> identity = rig_test::build_image(rig_test::identity_spec());
  rig::Rig rig{p.ports(), rig::ModelImage{identity.data(), identity.size()}, rig::BoardConfig{}, events};
};

TEST_F(RigLayerTest, ARefusedOperationChangesNothing) {
  bool clamped = false;
  const uint8_t digits[4] = {10, 20, 30, 40};
  ASSERT_EQ(rig.set_digits(digits, 3, &clamped), rig::Error::kOk);
  EXPECT_EQ(first3(), (std::vector<int>{10, 20, 30}));
  EXPECT_EQ(rig.set_digits(digits, 4, &clamped), rig::Error::kInvalid);  // a 3-channel board
  rig::TargetSolution solution;
  EXPECT_EQ(rig.set_target(rig::Point3{NAN, 0, 0}, &solution), rig::Error::kInvalid);
  rig::LimitsChange lease;
  lease.lease_ms = 5000;
  lease.end_lease = true;  // take a lease and end it at once: contradictory
  EXPECT_EQ(rig.set_limits(lease), rig::Error::kInvalid);
  EXPECT_FALSE(rig.safety().leased());
  EXPECT_EQ(first3(), (std::vector<int>{10, 20, 30}));
  rig.estop(p.clock.now);
  EXPECT_EQ(rig.set_digits(digits, 3, &clamped), rig::Error::kFault);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
  EXPECT_EQ(events.lines, (std::vector<std::string>{"fault 1"}));
}

TEST_F(RigLayerTest, TargetsGoThroughTheModelAndTheLimits) {
  rig::TargetSolution solution;
  ASSERT_EQ(rig.set_target(rig::Point3{20, 30, 100}, &solution), rig::Error::kOk);  // identity model
  EXPECT_EQ(first3(), (std::vector<int>{20, 30, 82}));  // 100 clamped to the default max digit
  EXPECT_TRUE(solution.clamped);
}

TEST_F(RigLayerTest, APlaybackReportsEachPointAndEndsVented) {
  const rig::Point3 points[2] = {{10, 20, 30}, {40, 50, 60}};
  rig::LoadSettings settings;
  settings.dwell_ms = 100;
  ASSERT_EQ(rig.load_waypoints(points, 2, false, settings), rig::Error::kOk);
  ASSERT_EQ(rig.play(p.clock.now), rig::Error::kOk);
  EXPECT_EQ(first3(), (std::vector<int>{10, 20, 30}));
  bool clamped = false;
  const uint8_t digits[3] = {1, 2, 3};
  EXPECT_EQ(rig.set_digits(digits, 3, &clamped), rig::Error::kBusy);
  for (int step = 0; step < 3; ++step) {
    p.clock.now += 100;
    rig.note_request(p.clock.now);  // a host that keeps talking: no link loss
    rig.update(p.clock.now);
  }
  EXPECT_EQ(events.lines, (std::vector<std::string>{"playback 1", "point 0", "point 1", "playback 3"}));
  EXPECT_EQ(events.points[1].target.y, 50.0f);
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
}

TEST_F(RigLayerTest, ALostLinkIsReportedBeforeThePlaybackItStops) {
  const rig::Point3 point{10, 20, 30};
  rig::LoadSettings settings;
  settings.dwell_ms = 60000;
  ASSERT_EQ(rig.load_waypoints(&point, 1, false, settings), rig::Error::kOk);
  rig.note_request(p.clock.now);
  ASSERT_EQ(rig.play(p.clock.now), rig::Error::kOk);
  p.clock.now += rig::kDefaultLinkTimeoutMs + 1;
  rig.update(p.clock.now);
  EXPECT_EQ(events.lines, (std::vector<std::string>{"playback 1", "point 0", "link lost", "playback 0"}));
  EXPECT_EQ(first3(), (std::vector<int>{0, 0, 0}));
}

TEST_F(RigLayerTest, TheRefusalThatLatchesTheBadFramesFaultIsAnsweredFirst) {
  std::vector<uint32_t> answered;
  for (uint32_t i = 0; i < rig::kBadFramesToFault; ++i) {
    rig.note_bad_frame(p.clock.now, [&](uint32_t total) {
      answered.push_back(total);
      events.lines.push_back("answer " + std::to_string(total));
    });
  }
  ASSERT_EQ(answered.size(), size_t{rig::kBadFramesToFault});
  EXPECT_EQ(answered.back(), rig::kBadFramesToFault);
  EXPECT_EQ(events.lines.back(), "fault 2");  // after the last answer
  EXPECT_EQ(events.lines[events.lines.size() - 2], "answer " + std::to_string(rig::kBadFramesToFault));
  EXPECT_EQ(rig.safety().fault(), rig::Fault::kBadFrames);
}

TEST_F(RigLayerTest, AnUploadRunsOnlyAfterItsCommitPassesEveryCheck) {
  rig_test::ImageSpec spec = rig_test::identity_spec();
  spec.upper = {80, 80, 80};
  spec.id[0] = 0xB7;
  const std::vector<uint8_t> image = rig_test::build_image(spec);
  rig::UploadBegin begin;
  begin.length = uint32_t(image.size());
  begin.crc32 = rig::crc32(image.data(), image.size());
  std::copy(image.begin() + 16, image.begin() + 32, begin.model_id);
  EXPECT_EQ(rig.model_commit().check, rig::ModelCheck::kIncomplete);  // nothing begun
  ASSERT_EQ(rig.model_begin(begin).error, rig::Error::kOk);
  for (size_t offset = 0; offset < image.size(); offset += rig::kFlashPageSize) {
    rig::UploadChunk chunk;
    chunk.offset = uint32_t(offset);
    chunk.data = image.data() + offset;
    chunk.size = std::min(image.size() - offset, rig::kFlashPageSize);
    chunk.crc32 = rig::crc32(chunk.data, chunk.size);
    ASSERT_EQ(rig.model_chunk(chunk).error, rig::Error::kOk);
  }
  EXPECT_EQ(rig.model_origin(), rig::ModelOrigin::kCompiledIn);  // not before the commit
  ASSERT_EQ(rig.model_commit().error, rig::Error::kOk);
  EXPECT_EQ(rig.model_origin(), rig::ModelOrigin::kUploaded);
  EXPECT_EQ(rig.model().id()[0], 0xB7);
  EXPECT_EQ(rig.uploader().received(), 0u);  // the upload is over

  begin.model_id[0] = 0x00;  // announced under another id
  ASSERT_EQ(rig.model_begin(begin).error, rig::Error::kOk);
  rig::UploadChunk whole;
  whole.data = image.data();
  whole.size = image.size();
  whole.crc32 = rig::crc32(image.data(), image.size());
  ASSERT_LE(image.size(), rig::kFlashPageSize);
  ASSERT_EQ(rig.model_chunk(whole).error, rig::Error::kOk);
  const rig::UploadResult refused = rig.model_commit();
  EXPECT_EQ(refused.error, rig::Error::kModelRejected);
  EXPECT_EQ(refused.check, rig::ModelCheck::kId);
  EXPECT_FALSE(rig.uploader().active());  // a refusal ends the upload
  EXPECT_EQ(rig.model_revert().error, rig::Error::kOk);
  EXPECT_EQ(rig.model_origin(), rig::ModelOrigin::kCompiledIn);
}

}  // namespace
