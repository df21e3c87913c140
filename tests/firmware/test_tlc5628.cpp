// TLC5628 words (datasheet: 12 bits, A2 A1 A0 RNG D7..D0, MSB first) and update ordering.
#include <gtest/gtest.h>

#include "board_fakes.hpp"
#include "rig/tlc5628.hpp"

namespace {

using rig::DacRange;
using rig::tlc5628_word;

TEST(Tlc5628Word, BitLayoutIsAddressRangeData) {
  // DACA, 1x, code 0 is all zeros; DACH, 2x, 0xFF is all twelve bits set.
  EXPECT_EQ(tlc5628_word(0, DacRange::kTimesOne, 0x00), 0x000);
  EXPECT_EQ(tlc5628_word(7, DacRange::kTimesTwo, 0xFF), 0xFFF);
  // DACC (A2 A1 A0 = 0 1 0), RNG = 1, D = 1010 0101: 0101 1010 0101.
  EXPECT_EQ(tlc5628_word(2, DacRange::kTimesTwo, 0xA5), 0b010110100101);
  // Each address bit alone.
  EXPECT_EQ(tlc5628_word(4, DacRange::kTimesOne, 0), 1u << 11);  // A2 (DACE)
  EXPECT_EQ(tlc5628_word(2, DacRange::kTimesOne, 0), 1u << 10);  // A1 (DACC)
  EXPECT_EQ(tlc5628_word(1, DacRange::kTimesOne, 0), 1u << 9);   // A0 (DACB)
  EXPECT_EQ(tlc5628_word(0, DacRange::kTimesTwo, 0), 1u << 8);   // RNG
  EXPECT_EQ(tlc5628_word(0, DacRange::kTimesOne, 0x80), 1u << 7);  // D7
  EXPECT_EQ(tlc5628_word(0, DacRange::kTimesOne, 0x01), 1u);       // D0
}

TEST(Tlc5628Word, WordsFitTwelveBits) {
  for (int out = 0; out < 8; ++out) {
    EXPECT_LT(tlc5628_word(static_cast<uint8_t>(out), DacRange::kTimesTwo, 0xFF), 1u << 12);
  }
}

TEST(Tlc5628, WriteLoadsEveryChannelThenPulsesLdacOnce) {
  rig_test::RecordingDac bus;
  rig::DacConfig config;
  rig::Tlc5628 dac(bus, config);
  const uint8_t codes[3] = {10, 20, 30};
  dac.write_channels(codes);
  ASSERT_EQ(bus.events.size(), 4u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_FALSE(bus.events[i].ldac);
    EXPECT_EQ(bus.events[i].word, tlc5628_word(static_cast<uint8_t>(i), config.range, codes[i]));
  }
  EXPECT_TRUE(bus.events[3].ldac);
}

TEST(Tlc5628, ChannelMapAndRangeAreApplied) {
  rig_test::RecordingDac bus;
  rig::DacConfig config;
  config.dac_output[0] = 5;  // regulator 0 on DACF
  config.dac_output[1] = 3;
  config.dac_output[2] = 7;
  config.range = DacRange::kTimesTwo;
  rig::Tlc5628 dac(bus, config);
  const uint8_t codes[3] = {1, 2, 3};
  dac.write_channels(codes);
  const std::vector<int> out = bus.outputs();
  EXPECT_EQ(out[5], 1);
  EXPECT_EQ(out[3], 2);
  EXPECT_EQ(out[7], 3);
  EXPECT_EQ(out[0], -1);  // never written
  for (int i = 0; i < 3; ++i) EXPECT_EQ((bus.events[i].word >> 8) & 1, 1) << "RNG bit";
}

TEST(Tlc5628, ZeroAllWritesEveryOutputBeforeOneLdac) {
  rig_test::RecordingDac bus;
  rig::Tlc5628 dac(bus, rig::DacConfig{});
  dac.zero_all();
  ASSERT_EQ(bus.events.size(), 9u);
  for (int i = 0; i < 8; ++i) {
    EXPECT_FALSE(bus.events[i].ldac);
    EXPECT_EQ(bus.events[i].word & 0xFF, 0);
  }
  EXPECT_TRUE(bus.events[8].ldac);
  EXPECT_EQ(bus.outputs(), std::vector<int>(8, 0));
}

}  // namespace
