// Frames on the byte stream: frame = COBS(payload || crc16 little-endian) followed by 0x00.
// The assembler takes bytes one at a time, resynchronises on every 0x00 and reports each
// frame as a payload or as exactly one error.
#pragma once

#include <cstddef>
#include <cstdint>

#include "rig/config.hpp"

namespace rig {

enum class FrameStatus : uint8_t {
  kNone = 0,      // no complete frame yet (or an empty frame: 0x00 0x00 is a no-op flush)
  kPayload,       // payload() holds a CRC-checked payload
  kOversize,      // more bytes than kMaxEncodedFrame before the delimiter; all were discarded
  kBadEncoding,   // not valid COBS (a truncated frame), or shorter than the CRC
  kCrcMismatch,   // decoded but the CRC does not match
};

class FrameAssembler {
 public:
  // Feeds one byte; on a delimiter returns what the finished frame was.
  FrameStatus push(uint8_t byte);

  const uint8_t* payload() const { return decoded_; }
  size_t payload_length() const { return payload_length_; }

 private:
  uint8_t encoded_[kMaxEncodedFrame] = {};
  uint8_t decoded_[kMaxDecodedFrame] = {};
  size_t encoded_length_ = 0;
  size_t payload_length_ = 0;
  bool overflowed_ = false;
};

constexpr size_t kMaxFrameOnWire = kMaxEncodedFrame + 1;  // with the delimiter

// Builds the on-wire frame for a payload (at most kMaxPayload bytes). Returns its length
// including the delimiter, or 0 when the payload is too long or `capacity` too small.
size_t encode_frame(const uint8_t* payload, size_t length, uint8_t* out, size_t capacity);

}  // namespace rig
