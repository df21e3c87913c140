// TI TLC5628 octal 8-bit DAC: word format and the order of a multi-channel update.
//
// A serial word is 12 bits, shifted MSB first: A2 A1 A0 RNG D7..D0. A2..A0 select the output
// (000 = DACA ... 111 = DACH), RNG selects the output range (0: Vo = Vref * D/256,
// 1: Vo = 2 * Vref * D/256), D is the code. To change all chambers at once the driver loads
// every channel's latch first (LDAC held high by the port) and pulses LDAC once at the end.
#pragma once

#include <cstdint>

#include "rig/config.hpp"
#include "rig/hal.hpp"

namespace rig {

enum class DacRange : uint8_t { kTimesOne = 0, kTimesTwo = 1 };

constexpr uint16_t tlc5628_word(uint8_t dac_output, DacRange range, uint8_t code) {
  return static_cast<uint16_t>(((dac_output & 0x7u) << 9) |
                               (static_cast<uint16_t>(range) << 8) | code);
}

// Which DAC output drives which regulator, and the range bit, for one board.
struct DacConfig {
  uint8_t channel_count = kDefaultChannelCount;
  uint8_t dac_output[kMaxChannels] = {0, 1, 2, 3, 4, 5, 6, 7};  // channel i -> DACA + map[i]
  // 1x: the LM324 stage on the rig board supplies the gain to 0-10 V; 2x is for boards without.
  DacRange range = DacRange::kTimesOne;
};

class Tlc5628 {
 public:
  Tlc5628(DacBus& bus, const DacConfig& config) : bus_(bus), config_(config) {}

  // Every one of the eight outputs (mapped or not) to code 0, one LDAC pulse.
  void zero_all();
  // One code per channel (channel_count of them), loaded in channel order, then one LDAC.
  void write_channels(const uint8_t* codes);

  const DacConfig& config() const { return config_; }

 private:
  DacBus& bus_;
  DacConfig config_;
};

}  // namespace rig
