// The safety supervisor: decides on the board, never trusting the host, what may reach the
// valves. Per-channel maximum digits (clamping), link-loss venting (with a link-timeout lease
// that ends by itself), and a latched fault state that only ClearFault leaves. It holds the
// current outputs and is the only writer of the DAC.
#pragma once

#include <cstdint>

#include "rig/config.hpp"
#include "rig/tlc5628.hpp"

namespace rig {

enum class Fault : uint8_t { kNone = 0, kEstop = 1, kBadFrames = 2, kWatchdog = 3 };

// How a link-timeout lease ended (rig.LeaseEnd).
enum class LeaseEnd : uint8_t { kNone = 0, kHost = 1, kLinkLoss = 2, kPlaybackEnd = 3 };

class SafetySupervisor {
 public:
  SafetySupervisor(Tlc5628& dac, uint8_t channel_count);

  // Zero every DAC output: the first thing the board does at boot.
  void begin(uint32_t now_ms);

  uint8_t channel_count() const { return channel_count_; }
  const uint8_t* outputs() const { return outputs_; }
  const uint8_t* max_digits() const { return max_digit_; }
  // The link timeout in force: a lease's while one is held, else the configured one.
  uint32_t link_timeout_ms() const { return leased_ ? lease_ms_ : configured_timeout_ms_; }
  uint32_t configured_link_timeout_ms() const { return configured_timeout_ms_; }

  // Clamps each requested digit (channel_count of them) to its limit, writes the DAC with one
  // LDAC pulse and returns true when any value was clamped. Callers check faulted() first.
  bool apply(const uint8_t* requested);
  void vent();  // every channel to 0

  // A lower limit re-applies the current outputs so nothing stays above it.
  void set_max_digit(uint8_t channel, uint8_t max_digit);
  void set_link_timeout_ms(uint32_t timeout_ms) { configured_timeout_ms_ = timeout_ms; }

  // A lease: a link timeout for one run, in force until end_lease(), which the board calls by
  // itself at the first link loss (check_link) and at the end of a standalone playback. A new
  // lease replaces the one in force. RAM only: a reset ends it too.
  void lease_link_timeout(uint32_t timeout_ms) {
    lease_ms_ = timeout_ms;
    leased_ = true;
  }
  void end_lease(LeaseEnd why) {
    if (!leased_) return;
    leased_ = false;
    lease_end_ = why;
  }
  bool leased() const { return leased_; }
  LeaseEnd lease_end() const { return lease_end_; }  // of the last lease that ended

  // Link supervision: any valid frame is activity. Returns true once when the host has been
  // silent longer than the timeout while the link was active (then the outputs are vented and
  // a lease ends); `exempt` (standalone playback) suspends the check.
  void note_link_activity(uint32_t now_ms);
  bool check_link(uint32_t now_ms, bool exempt);
  bool link_lost() const { return link_lost_; }
  void clear_link_lost() { link_lost_ = false; }

  // Bad frames: kBadFramesToFault in a row latch Fault::kBadFrames. Returns true when this
  // frame raised the fault.
  bool note_bad_frame();
  void note_good_frame() { consecutive_bad_frames_ = 0; }
  uint32_t bad_frames_total() const { return bad_frames_total_; }

  void raise_fault(Fault cause);  // latch and vent
  void clear_fault();             // outputs stay vented
  bool faulted() const { return fault_ != Fault::kNone; }
  Fault fault() const { return fault_; }

 private:
  Tlc5628& dac_;
  uint8_t channel_count_;
  uint8_t outputs_[kMaxChannels] = {};
  uint8_t max_digit_[kMaxChannels] = {};
  uint32_t configured_timeout_ms_ = kDefaultLinkTimeoutMs;
  uint32_t lease_ms_ = 0;
  bool leased_ = false;
  LeaseEnd lease_end_ = LeaseEnd::kNone;
  uint32_t last_activity_ms_ = 0;
  bool link_active_ = false;
  bool link_lost_ = false;
  uint32_t consecutive_bad_frames_ = 0;
  uint32_t bad_frames_total_ = 0;
  Fault fault_ = Fault::kNone;
};

}  // namespace rig
