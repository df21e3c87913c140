// What the rig layer answers a request with: the values of the wire's rig.ErrorCode that a
// request's handling can produce (wire_enums.cpp checks each one). The frame errors (CRC,
// decode, oversize) and an unknown request are the protocol layer's own.
#pragma once

#include <cstdint>

namespace rig {

enum class Error : uint8_t {
  kOk = 0,
  kInvalid = 4,         // the request's arguments are invalid
  kFault = 5,           // refused: the board is in the latched fault state
  kNoModel = 6,         // targets without a usable model
  kNoTrajectory = 7,    // nothing loaded (or stored) to play or store
  kBusy = 8,            // refused during a playback
  kStorage = 10,        // no (persistent) storage, or a flash write failed
  kModelRejected = 11,  // a model upload failed a check (ModelCheck says which)
  kStoreOccupied = 14,  // the store holds a digit (learned) trajectory: replace it explicitly
};

}  // namespace rig
