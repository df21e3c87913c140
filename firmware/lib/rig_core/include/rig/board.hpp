// The board's main-loop object, the same on the Due and the virtual Due: the rig layer
// (rig/rig.hpp: safety, playback, targets, the model, the store; no protobuf) behind the
// protocol layer (rig/protocol.hpp: frames, decoding, dispatch, every answer and telemetry),
// the way ArduPilot keeps GCS_MAVLink apart from the vehicle. begin() zeroes the outputs before
// anything else, then picks the model (a persisted upload if its slot checks out, else the
// compiled-in one) and starts the stored trajectory marked to play at power-up; poll() is one
// non-blocking pass: read the link and answer complete frames, watch the e-stop input and the
// link, step playback, flush replies, kick the watchdog.
#pragma once

#include <cstdint>

#include "rig/hal.hpp"
#include "rig/model_image.hpp"
#include "rig/protocol.hpp"
#include "rig/rig.hpp"

namespace rig {

class Board {
 public:
  Board(const Ports& ports, const ModelImage& compiled_in, const BoardConfig& config);

  void begin();
  void poll();
  // What a Vent request does (stop playback, all channels to 0), for a target shutting down.
  void vent() { rig_.vent(); }

  // Read-only views for the targets and tests.
  const uint8_t* outputs() const { return rig_.safety().outputs(); }
  const SafetySupervisor& safety() const { return rig_.safety(); }
  const Player& player() const { return rig_.player(); }
  const Trajectory& trajectory() const { return rig_.trajectory(); }
  const Model& model() const { return rig_.model(); }
  ModelOrigin model_origin() const { return rig_.model_origin(); }
  uint32_t dropped_tx_frames() const { return protocol_.dropped_frames(); }

 private:
  Clock& clock_;
  Watchdog& watchdog_;
  // The protocol first: the rig reports its events to it from begin() on.
  Protocol protocol_;
  Rig rig_;
};

}  // namespace rig
