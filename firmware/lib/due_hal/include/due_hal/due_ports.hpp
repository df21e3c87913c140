// The Arduino Due's implementation of the core's HAL ports (rig/hal.hpp). Thin by design:
// every decision lives in the portable core; these classes only move bits.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "rig/hal.hpp"

namespace due_hal {

// Wiring of the TLC5628 on the rig board (Arduino pin numbers). DATA and CLK may be any
// pins: the bus is bit-banged, because LOAD and LDAC are separate GPIOs anyway and the SPI
// peripheral's chip-select has the opposite polarity of LOAD (LOAD idles high, pulses low).
struct DacPins {
  uint8_t data = 2;
  uint8_t clk = 3;
  uint8_t load = 4;
  uint8_t ldac = 5;
};

// How long the watchdog waits for a kick before it resets the SAM3X (WDT_MR is written once
// per reset, in watchdogSetup(), see watchdog.cpp).
constexpr uint32_t kWatchdogTimeoutMs = 500;

class DueClock final : public rig::Clock {
 public:
  uint32_t millis() override;
};

// The native USB port (SerialUSB): opening it does not reset the board, unlike the
// programming port, whose 16U2 bridge toggles the SAM3X's reset on open.
class UsbSerialLink final : public rig::ByteStream {
 public:
  void begin();
  size_t read(uint8_t* buffer, size_t capacity) override;
  // Writes only while a host holds the port open, at most one USB packet per call, so a
  // host that stopped reading cannot block the main loop (and trip the watchdog).
  size_t write(const uint8_t* data, size_t length) override;
};

class Tlc5628Pins final : public rig::DacBus {
 public:
  explicit Tlc5628Pins(const DacPins& pins) : pins_(pins) {}
  void begin();  // LOAD and LDAC idle high, CLK high
  void shift_word(uint16_t word12) override;
  void pulse_ldac() override;

 private:
  DacPins pins_;
};

class DueWatchdog final : public rig::Watchdog {
 public:
  void kick() override;
  bool caused_last_reset() override;  // RSTC_SR.RSTTYP == watchdog reset
};

// One blob in the last pages of flash bank 1 (0xFF000..0xFFFFF, away from the sketch in bank
// 0), written with the EEFC1's erase-and-write-page command straight from this file: the code
// runs from bank 0 while bank 1 is programmed, so no RAM function and no IAP call is needed.
// A header (magic, length, CRC-16) guards against reading an erased or torn blob. Uploading a
// sketch with bossac erases the whole flash, and this blob with it.
class FlashBlobStore final : public rig::BlobStore {
 public:
  size_t load(uint8_t* buffer, size_t capacity) override;
  bool save(const uint8_t* data, size_t length) override;
};

}  // namespace due_hal
