// The safety supervisor: limits and clamping, link-loss venting, fault latching.
#include <gtest/gtest.h>

#include "board_fakes.hpp"
#include "rig/safety.hpp"

namespace {

struct SafetyRig {
  rig_test::RecordingDac bus;
  rig::Tlc5628 dac{bus, rig::DacConfig{}};
  rig::SafetySupervisor safety{dac, 3};
};

TEST(Safety, BeginZeroesEveryOutput) {
  SafetyRig r;
  r.safety.begin(0);
  EXPECT_EQ(r.bus.outputs(), std::vector<int>(8, 0));
}

TEST(Safety, DefaultLimitIs82AndValuesAboveAreClamped) {
  SafetyRig r;
  r.safety.begin(0);
  for (int c = 0; c < 3; ++c) EXPECT_EQ(r.safety.max_digits()[c], 82);
  const uint8_t below[3] = {0, 50, 82};
  EXPECT_FALSE(r.safety.apply(below));
  EXPECT_EQ(r.bus.outputs()[2], 82);
  const uint8_t above[3] = {83, 10, 255};
  EXPECT_TRUE(r.safety.apply(above));
  EXPECT_EQ(r.safety.outputs()[0], 82);
  EXPECT_EQ(r.safety.outputs()[1], 10);
  EXPECT_EQ(r.safety.outputs()[2], 82);
  const std::vector<int> out = r.bus.outputs();
  EXPECT_EQ(out[0], 82);
  EXPECT_EQ(out[2], 82);
}

TEST(Safety, RaisedLimitAllowsMcKibbenRangeAndLoweredLimitCutsCurrentOutput) {
  SafetyRig r;
  r.safety.begin(0);
  for (uint8_t c = 0; c < 3; ++c) r.safety.set_max_digit(c, 117);
  const uint8_t request[3] = {117, 100, 90};
  EXPECT_FALSE(r.safety.apply(request));
  r.safety.set_max_digit(0, 60);  // an output above the new limit is cut at once
  EXPECT_EQ(r.bus.outputs()[0], 60);
  EXPECT_EQ(r.bus.outputs()[1], 100);
}

TEST(Safety, LinkLossVentsAfterTheTimeoutOnlyOnce) {
  SafetyRig r;
  r.safety.begin(0);
  r.safety.note_link_activity(100);
  const uint8_t request[3] = {40, 40, 40};
  r.safety.apply(request);
  EXPECT_FALSE(r.safety.check_link(2100, false));  // exactly the timeout: still alive
  EXPECT_EQ(r.bus.outputs()[0], 40);
  EXPECT_TRUE(r.safety.check_link(2101, false));
  EXPECT_EQ(r.bus.outputs()[0], 0);
  EXPECT_TRUE(r.safety.link_lost());
  EXPECT_FALSE(r.safety.check_link(9000, false));  // reported once
}

TEST(Safety, NoLinkLossBeforeTheHostEverSpoke) {
  SafetyRig r;
  r.safety.begin(0);
  EXPECT_FALSE(r.safety.check_link(100000, false));
  EXPECT_FALSE(r.safety.link_lost());
}

TEST(Safety, ExemptPlaybackIgnoresSilence) {
  SafetyRig r;
  r.safety.begin(0);
  r.safety.note_link_activity(0);
  EXPECT_FALSE(r.safety.check_link(50000, true));
  EXPECT_FALSE(r.safety.check_link(50000 + 2000, false));  // timeout restarts after the exemption
  EXPECT_TRUE(r.safety.check_link(50000 + 2001, false));
}

TEST(Safety, LinkTimeoutIsSettable) {
  SafetyRig r;
  r.safety.begin(0);
  r.safety.set_link_timeout_ms(500);
  r.safety.note_link_activity(0);
  EXPECT_FALSE(r.safety.check_link(500, false));
  EXPECT_TRUE(r.safety.check_link(501, false));
}

TEST(Safety, EightBadFramesInARowLatchAFaultThatVents) {
  SafetyRig r;
  r.safety.begin(0);
  const uint8_t request[3] = {30, 30, 30};
  r.safety.apply(request);
  for (uint32_t i = 1; i < rig::kBadFramesToFault; ++i) EXPECT_FALSE(r.safety.note_bad_frame());
  EXPECT_FALSE(r.safety.faulted());
  EXPECT_TRUE(r.safety.note_bad_frame());
  EXPECT_TRUE(r.safety.faulted());
  EXPECT_EQ(r.safety.fault(), rig::Fault::kBadFrames);
  EXPECT_EQ(r.bus.outputs()[0], 0);
  EXPECT_FALSE(r.safety.note_bad_frame());  // raised once
  EXPECT_EQ(r.safety.bad_frames_total(), rig::kBadFramesToFault + 1);
}

TEST(Safety, AGoodFrameResetsTheRun) {
  SafetyRig r;
  r.safety.begin(0);
  for (int round = 0; round < 3; ++round) {
    for (uint32_t i = 1; i < rig::kBadFramesToFault; ++i) r.safety.note_bad_frame();
    r.safety.note_good_frame();
  }
  EXPECT_FALSE(r.safety.faulted());
}

TEST(Safety, ClearFaultLeavesTheLatchWithOutputsVented) {
  SafetyRig r;
  r.safety.begin(0);
  r.safety.raise_fault(rig::Fault::kEstop);
  EXPECT_TRUE(r.safety.faulted());
  r.safety.clear_fault();
  EXPECT_FALSE(r.safety.faulted());
  EXPECT_EQ(r.bus.outputs()[0], 0);
  for (uint32_t i = 1; i < rig::kBadFramesToFault; ++i) EXPECT_FALSE(r.safety.note_bad_frame());
}

}  // namespace
