// Test doubles for the HAL ports: a settable clock, a link with scripted input and captured
// output, a DAC bus that records every word and LDAC pulse in order, a watchdog that counts
// kicks, the flash in memory with injected failures, a settable e-stop input. Plus helpers to
// speak the real protocol with nanopb.
#pragma once

#include <cstddef>
#include <cstdint>
#include <algorithm>
#include <deque>
#include <vector>

#include <pb_decode.h>
#include <pb_encode.h>

#include "rig.pb.h"
#include "rig/framing.hpp"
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

// A complete on-wire frame for a payload.
inline std::vector<uint8_t> frame(const std::vector<uint8_t>& payload) {
  uint8_t wire[rig::kMaxFrameOnWire];
  const size_t n = rig::encode_frame(payload.data(), payload.size(), wire, sizeof wire);
  return std::vector<uint8_t>(wire, wire + n);
}

inline std::vector<uint8_t> encode_request(const rig_Request& request) {
  uint8_t buffer[rig::kMaxPayload];
  pb_ostream_t stream = pb_ostream_from_buffer(buffer, sizeof buffer);
  if (!pb_encode(&stream, rig_Request_fields, &request)) return {};
  return std::vector<uint8_t>(buffer, buffer + stream.bytes_written);
}

inline std::vector<uint8_t> request_frame(const rig_Request& request) {
  return frame(encode_request(request));
}

// Splits the captured output into frames and decodes each as a BoardMessage; the test fails
// on anything that is not a valid frame.
inline std::vector<rig_BoardMessage> decode_messages(const std::vector<uint8_t>& bytes) {
  std::vector<rig_BoardMessage> messages;
  rig::FrameAssembler assembler;
  for (uint8_t byte : bytes) {
    const rig::FrameStatus status = assembler.push(byte);
    if (status == rig::FrameStatus::kNone) continue;
    rig_BoardMessage message = rig_BoardMessage_init_zero;
    if (status == rig::FrameStatus::kPayload) {
      pb_istream_t stream = pb_istream_from_buffer(assembler.payload(), assembler.payload_length());
      if (!pb_decode(&stream, rig_BoardMessage_fields, &message)) message.which_kind = 0xFFFF;
    } else {
      message.which_kind = 0xFFFF;  // marks a board frame that did not decode
    }
    messages.push_back(message);
  }
  return messages;
}

}  // namespace rig_test
