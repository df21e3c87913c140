// The virtual Due's other ports: a clock that may run faster than real time, the TLC5628 as
// eight input/output latches published over UDP on every LDAC, a watchdog that only counts,
// the flash as a file, and the e-stop input as the presence of a file.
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

// The Due's flash bank 1 as a file of kStorePages pages: read into memory at start-up (the
// core reads it in place, as the Due reads its flash), every page write also written to the
// file at once. A killed process leaves every page it wrote; the file does not survive the
// host machine losing power mid-write (no fsync), which the virtual Due does not model.
// Empty path: the pages live in memory only (models upload, nothing survives the process).
class FileFlash final : public rig::Flash {
 public:
  explicit FileFlash(std::string path) : path_(std::move(path)) {}
  ~FileFlash();
  FileFlash(const FileFlash&) = delete;
  FileFlash& operator=(const FileFlash&) = delete;

  // Opens (or creates, erased to 0xFF) the file and locks it (flock, exclusive); false with
  // *error set when it cannot, when another FileFlash holds it, or when it is not a flash image
  // of the right size.
  bool open(std::string* error);

  size_t page_count() const override { return open_ ? rig::kStorePages : 0; }
  const uint8_t* data() const override { return open_ ? region_ : nullptr; }
  bool write_page(size_t page, const uint8_t* bytes) override;
  bool persistent() const override { return fd_ >= 0; }

 private:
  std::string path_;
  int fd_ = -1;
  bool open_ = false;
  uint8_t region_[rig::kStorePages * rig::kFlashPageSize];
};

// The e-stop input: active while a file exists (tests and operators create and delete it).
// Checked at most every 5 ms of real time, so the main loop does not stat() on every pass.
class FileInput final : public rig::DigitalInput {
 public:
  explicit FileInput(std::string path) : path_(std::move(path)) {}
  bool present() const override { return !path_.empty(); }
  bool active() override;

 private:
  std::string path_;
  std::chrono::steady_clock::time_point checked_{};
  bool active_ = false;
};

}  // namespace sim
