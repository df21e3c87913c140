// The Arduino Due sketch: the portable core's rig::Board over the Due's ports. Everything
// that decides lives in firmware/lib/rig_core; this file only wires it up.
#include <Arduino.h>

#include "due_hal/due_ports.hpp"
#include "rig/board.hpp"
#include "rig/model.hpp"

namespace {

due_hal::DueClock clock_port;
due_hal::UsbSerialLink link_port;
due_hal::Tlc5628Pins dac_port{due_hal::DacPins{}};
due_hal::DueWatchdog watchdog_port;
due_hal::FlashBlobStore store_port;

const rig::Ports ports{clock_port, link_port, dac_port, watchdog_port, store_port};
rig::BoardConfig board_config() {
  rig::BoardConfig config;
  config.board_id = "due";
  return config;
}
rig::Board board(ports, rig::default_model(), board_config());

}  // namespace

void setup() {
  dac_port.begin();
  board.begin();  // zeroes the DAC outputs first, then reads the stored trajectory
  link_port.begin();
}

void loop() { board.poll(); }
