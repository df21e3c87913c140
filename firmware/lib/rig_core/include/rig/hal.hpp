// The hardware abstraction the portable core is written against. Each target (the Due,
// the virtual Due) supplies one implementation of each port; the core never sees Arduino.
// Ports are plain abstract classes: one vtable each, no heap, no exceptions.
#pragma once

#include <cstddef>
#include <cstdint>

namespace rig {

// Monotonic milliseconds since boot (wraps after ~49 days; the core compares with unsigned
// differences). The virtual Due may run it faster than real time.
class Clock {
 public:
  virtual uint32_t millis() = 0;

 protected:
  ~Clock() = default;
};

// The host link: a byte stream (USB CDC on the Due, a pseudo-terminal on the virtual Due).
// Both calls are non-blocking and return how many bytes moved.
class ByteStream {
 public:
  virtual size_t read(uint8_t* buffer, size_t capacity) = 0;
  virtual size_t write(const uint8_t* data, size_t length) = 0;

 protected:
  ~ByteStream() = default;
};

// The TLC5628's serial interface, at pin level. The core builds the 12-bit words and decides
// the order (all words with LDAC high, then one LDAC pulse); the port only moves bits.
class DacBus {
 public:
  // Shift one 12-bit word MSB first (data taken on CLK's falling edge), then pulse LOAD.
  virtual void shift_word(uint16_t word12) = 0;
  // Pulse LDAC low: every loaded DAC latch updates its output at once.
  virtual void pulse_ldac() = 0;

 protected:
  ~DacBus() = default;
};

// The hardware watchdog: enabled at start-up by the target, kicked once per main-loop pass.
class Watchdog {
 public:
  virtual void kick() = 0;
  // True when the last reset was caused by the watchdog (RSTC_SR on the SAM3X).
  virtual bool caused_last_reset() = 0;

 protected:
  ~Watchdog() = default;
};

// Non-volatile storage for one blob (the standalone trajectory): flash on the Due, a file on
// the virtual Due.
class BlobStore {
 public:
  // Copies the stored blob into buffer; returns its length, or 0 when none is stored or it
  // does not fit.
  virtual size_t load(uint8_t* buffer, size_t capacity) = 0;
  virtual bool save(const uint8_t* data, size_t length) = 0;

 protected:
  ~BlobStore() = default;
};

struct Ports {
  Clock& clock;
  ByteStream& link;
  DacBus& dac;
  Watchdog& watchdog;
  BlobStore& store;
};

}  // namespace rig
