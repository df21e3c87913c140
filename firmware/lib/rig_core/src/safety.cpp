#include "rig/safety.hpp"

namespace rig {

SafetySupervisor::SafetySupervisor(Tlc5628& dac, uint8_t channel_count)
    : dac_(dac), channel_count_(channel_count > kMaxChannels ? kMaxChannels : channel_count) {
  for (uint8_t c = 0; c < kMaxChannels; ++c) max_digit_[c] = kDefaultMaxDigit;
}

void SafetySupervisor::begin(uint32_t now_ms) {
  for (uint8_t c = 0; c < kMaxChannels; ++c) outputs_[c] = 0;
  dac_.zero_all();
  last_activity_ms_ = now_ms;
}

bool SafetySupervisor::apply(const uint8_t* requested) {
  bool clamped = false;
  for (uint8_t c = 0; c < channel_count_; ++c) {
    uint8_t value = requested[c];
    if (value > max_digit_[c]) {
      value = max_digit_[c];
      clamped = true;
    }
    outputs_[c] = value;
  }
  dac_.write_channels(outputs_);
  return clamped;
}

void SafetySupervisor::vent() {
  for (uint8_t c = 0; c < kMaxChannels; ++c) outputs_[c] = 0;
  dac_.write_channels(outputs_);
}

void SafetySupervisor::set_max_digit(uint8_t channel, uint8_t max_digit) {
  if (channel >= channel_count_) return;
  max_digit_[channel] = max_digit;
  if (outputs_[channel] > max_digit) {
    uint8_t current[kMaxChannels];
    for (uint8_t c = 0; c < kMaxChannels; ++c) current[c] = outputs_[c];
    apply(current);
  }
}

void SafetySupervisor::note_link_activity(uint32_t now_ms) {
  last_activity_ms_ = now_ms;
  link_active_ = true;
}

bool SafetySupervisor::check_link(uint32_t now_ms, bool exempt) {
  if (exempt) {
    last_activity_ms_ = now_ms;  // the timeout restarts when standalone playback ends
    return false;
  }
  if (!link_active_ || now_ms - last_activity_ms_ <= link_timeout_ms()) return false;
  link_active_ = false;
  link_lost_ = true;
  vent();
  end_lease(LeaseEnd::kLinkLoss);  // the next host starts from the configured timeout
  return true;
}

bool SafetySupervisor::note_bad_frame() {
  ++bad_frames_total_;
  ++consecutive_bad_frames_;
  if (consecutive_bad_frames_ >= kBadFramesToFault && !faulted()) {
    raise_fault(Fault::kBadFrames);
    return true;
  }
  return false;
}

void SafetySupervisor::raise_fault(Fault cause) {
  fault_ = cause;
  vent();
}

void SafetySupervisor::clear_fault() {
  fault_ = Fault::kNone;
  consecutive_bad_frames_ = 0;
}

}  // namespace rig
