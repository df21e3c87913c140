// Test doubles for the HAL ports: a settable clock, a link with scripted input and captured
// output, a DAC bus that records every word and LDAC pulse in order, a watchdog that counts
// kicks, the flash in memory with injected failures, a settable e-stop input. No protobuf: the
// rig layer's tests use them without the wire (board_fakes.hpp adds the protocol helpers).
#pragma once

#include <cstddef>
#include <cstdint>
#include <algorithm>
#include <deque>
#include <vector>

#include "rig/config.hpp"
#include "rig/hal.hpp"

namespace rig_test {

class FakeClock final : public rig::Clock {
 public:
  uint32_t millis() override { return now; }
  uint32_t now = 0;
};

class FakeLink final : public rig::ByteStream {
 public:
  size_t read(uint8_t* buffer, size_t capacity) override {
    size_t n = 0;
    while (n < capacity && !input.empty()) {
      buffer[n++] = input.front();
      input.pop_front();
    }
    return n;
  }
  size_t write(const uint8_t* data, size_t length) override {
    const size_t taken = length < accepting ? length : accepting;  // a host that stops reading
    output.insert(output.end(), data, data + taken);
    if (accepting != SIZE_MAX) accepting -= taken;
    return taken;
  }
  size_t accepting = SIZE_MAX;  // bytes the host will still read
  void send(const std::vector<uint8_t>& bytes) { input.insert(input.end(), bytes.begin(), bytes.end()); }

  std::deque<uint8_t> input;
  std::vector<uint8_t> output;
};

struct DacEvent {
  bool ldac;      // false: a shifted word
  uint16_t word;  // the 12-bit word when !ldac
};

class RecordingDac final : public rig::DacBus {
 public:
  void shift_word(uint16_t word12) override { events.push_back({false, word12}); }
  void pulse_ldac() override { events.push_back({true, 0}); }

  // The code each output holds after the recorded LDAC pulses (what the chip would drive).
  std::vector<int> outputs() const {
    std::vector<int> input(8, -1), latched(8, -1);
    for (const DacEvent& e : events) {
      if (e.ldac) {
        latched = input;
      } else {
        input[(e.word >> 9) & 7] = e.word & 0xFF;
      }
    }
    return latched;
  }
  std::vector<DacEvent> events;
};

class FakeWatchdog final : public rig::Watchdog {
 public:
  void kick() override { ++kicks; }
  bool caused_last_reset() override { return last_reset_was_watchdog; }
  int kicks = 0;
  bool last_reset_was_watchdog = false;
};

// The flash region in memory, erased to 0xFF; `fail_after` makes the n-th next page write fail
// (a controller error, or a power cut for a test that then builds a new board over the same
// memory), `writes` counts page writes. With `tear`, the first failing write is a power cut in
// the middle of that page: it is left erased with only its first half programmed.
class MemoryFlash final : public rig::Flash {
 public:
  explicit MemoryFlash(size_t pages = rig::kStorePages) : bytes(pages * kPageSize, 0xFF) {}
  size_t page_count() const override { return bytes.size() / kPageSize; }
  const uint8_t* data() const override { return bytes.empty() ? nullptr : bytes.data(); }
  bool write_page(size_t page, const uint8_t* data) override {
    if (page >= page_count()) return false;
    if (fail_after == 0) {
      if (tear) {
        const auto at = bytes.begin() + static_cast<long>(page * kPageSize);
        std::fill(at, at + static_cast<long>(kPageSize), uint8_t{0xFF});
        std::copy(data, data + kPageSize / 2, at);
        tear = false;
      }
      return false;
    }
    if (fail_after > 0) --fail_after;
    std::copy(data, data + kPageSize, bytes.begin() + static_cast<long>(page * kPageSize));
    ++writes;
    return true;
  }
  bool persistent() const override { return keeps_pages; }
  std::vector<uint8_t> bytes;
  int fail_after = -1;  // -1: never fail
  bool tear = false;
  int writes = 0;
  bool keeps_pages = true;
};

class FakeInput final : public rig::DigitalInput {
 public:
  bool present() const override { return wired; }
  bool active() override { return level; }
  bool wired = true;
  bool level = false;
};

struct FakePorts {
  FakeClock clock;
  FakeLink link;
  RecordingDac dac;
  FakeWatchdog watchdog;
  MemoryFlash flash;
  FakeInput estop;
  rig::Ports ports() { return rig::Ports{clock, link, dac, watchdog, flash, estop}; }
};

}  // namespace rig_test
