#include <Arduino.h>

#include "due_hal/due_ports.hpp"

namespace due_hal {

uint32_t DueClock::millis() { return ::millis(); }

void UsbSerialLink::begin() { SerialUSB.begin(0); }  // the baud rate means nothing on USB

size_t UsbSerialLink::read(uint8_t* buffer, size_t capacity) {
  size_t count = 0;
  while (count < capacity && SerialUSB.available() > 0) {
    const int byte = SerialUSB.read();
    if (byte < 0) break;
    buffer[count++] = static_cast<uint8_t>(byte);
  }
  return count;
}

size_t UsbSerialLink::write(const uint8_t* data, size_t length) {
  if (!SerialUSB) return 0;  // no host holds the port open (DTR low)
  const int room = SerialUSB.availableForWrite();
  if (room <= 0) return 0;
  return SerialUSB.write(data, length < static_cast<size_t>(room) ? length : room);
}

void Tlc5628Pins::begin() {
  pinMode(pins_.data, OUTPUT);
  pinMode(pins_.clk, OUTPUT);
  pinMode(pins_.load, OUTPUT);
  pinMode(pins_.ldac, OUTPUT);
  digitalWrite(pins_.load, HIGH);
  digitalWrite(pins_.ldac, HIGH);
  digitalWrite(pins_.clk, HIGH);
}

void Tlc5628Pins::shift_word(uint16_t word12) {
  // MSB first; the TLC5628 takes DATA on CLK's falling edge while LOAD is high.
  for (int bit = 11; bit >= 0; --bit) {
    digitalWrite(pins_.clk, HIGH);
    digitalWrite(pins_.data, (word12 >> bit) & 1u ? HIGH : LOW);
    digitalWrite(pins_.clk, LOW);
  }
  digitalWrite(pins_.clk, HIGH);
  // LOAD low latches the word into the addressed DAC's input latch (LDAC stays high, so the
  // output waits for pulse_ldac).
  digitalWrite(pins_.load, LOW);
  digitalWrite(pins_.load, HIGH);
}

void Tlc5628Pins::pulse_ldac() {
  digitalWrite(pins_.ldac, LOW);
  digitalWrite(pins_.ldac, HIGH);
}

void DueWatchdog::kick() { watchdogReset(); }

bool DueWatchdog::caused_last_reset() {
  constexpr uint32_t kWatchdogReset = 2;  // RSTTYP: 0 general, 1 backup, 2 watchdog, ...
  return ((RSTC->RSTC_SR & RSTC_SR_RSTTYP_Msk) >> RSTC_SR_RSTTYP_Pos) == kWatchdogReset;
}

}  // namespace due_hal
