#include "rig/board.hpp"

namespace rig {

Board::Board(const Ports& ports, const ModelImage& compiled_in, const BoardConfig& config)
    : clock_(ports.clock),
      watchdog_(ports.watchdog),
      protocol_(ports.clock, ports.link, rig_, config.board_id),
      rig_(ports, compiled_in, config, protocol_) {}

void Board::begin() {
  rig_.begin();
  watchdog_.kick();
}

void Board::poll() {
  const uint32_t now = clock_.millis();
  protocol_.receive(now);
  rig_.update(now);
  protocol_.flush();
  watchdog_.kick();
}

}  // namespace rig
