#include "rig/tlc5628.hpp"

namespace rig {

void Tlc5628::zero_all() {
  for (uint8_t output = 0; output < kDacOutputs; ++output) {
    bus_.shift_word(tlc5628_word(output, config_.range, 0));
  }
  bus_.pulse_ldac();
}

void Tlc5628::write_channels(const uint8_t* codes) {
  for (uint8_t channel = 0; channel < config_.channel_count; ++channel) {
    bus_.shift_word(tlc5628_word(config_.dac_output[channel], config_.range, codes[channel]));
  }
  bus_.pulse_ldac();
}

}  // namespace rig
