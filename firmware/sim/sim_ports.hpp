// The virtual Due's other ports: a clock that may run faster than real time, the TLC5628 as
// eight input/output latches published over UDP on every LDAC, a watchdog that only counts,
// and the BlobStore as a file.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <string>

#include "rig/config.hpp"
#include "rig/hal.hpp"

namespace sim {

class ScaledClock final : public rig::Clock {
 public:
  explicit ScaledClock(double time_scale);
  uint32_t millis() override;

 private:
  std::chrono::steady_clock::time_point start_;
  double time_scale_;
};

// Decodes each 12-bit word like the chip (A2..A0 select the input latch, D7..D0 the code) and
// on LDAC copies the input latches to the outputs and sends
// "latch <board_ms> <c0> ... <c7>\n" to 127.0.0.1:<port> (no datagram when port is 0).
class UdpDacTap final : public rig::DacBus {
 public:
  UdpDacTap(rig::Clock& clock, int port);
  ~UdpDacTap();
  UdpDacTap(const UdpDacTap&) = delete;
  UdpDacTap& operator=(const UdpDacTap&) = delete;

  void shift_word(uint16_t word12) override;
  void pulse_ldac() override;
  const uint8_t* outputs() const { return output_; }

 private:
  rig::Clock& clock_;
  int socket_ = -1;
  int port_ = 0;
  uint8_t input_[rig::kDacOutputs] = {};
  uint8_t output_[rig::kDacOutputs] = {};
};

class SimWatchdog final : public rig::Watchdog {
 public:
  explicit SimWatchdog(bool report_watchdog_reset) : reset_(report_watchdog_reset) {}
  void kick() override { ++kicks_; }
  bool caused_last_reset() override { return reset_; }

 private:
  bool reset_;
  uint64_t kicks_ = 0;
};

// Empty path: nothing is stored (load returns 0, save fails).
class FileBlobStore final : public rig::BlobStore {
 public:
  explicit FileBlobStore(std::string path) : path_(std::move(path)) {}
  size_t load(uint8_t* buffer, size_t capacity) override;
  bool save(const uint8_t* data, size_t length) override;

 private:
  std::string path_;
};

}  // namespace sim
