#include "rig/framing.hpp"

#include "rig/cobs.hpp"
#include "rig/crc16.hpp"

namespace rig {

FrameStatus FrameAssembler::push(uint8_t byte) {
  if (byte != 0) {
    if (encoded_length_ < kMaxEncodedFrame) {
      encoded_[encoded_length_++] = byte;
    } else {
      overflowed_ = true;  // keep discarding until the delimiter resynchronises us
    }
    return FrameStatus::kNone;
  }
  const size_t length = encoded_length_;
  const bool overflowed = overflowed_;
  encoded_length_ = 0;
  overflowed_ = false;
  payload_length_ = 0;
  if (overflowed) return FrameStatus::kOversize;
  if (length == 0) return FrameStatus::kNone;
  size_t decoded = 0;
  if (!cobs_decode(encoded_, length, decoded_, sizeof decoded_, &decoded) || decoded < kCrcSize) {
    return FrameStatus::kBadEncoding;
  }
  const size_t body = decoded - kCrcSize;
  const uint16_t received =
      static_cast<uint16_t>(decoded_[body] | (static_cast<uint16_t>(decoded_[body + 1]) << 8));
  if (crc16_ccitt_false(decoded_, body) != received) return FrameStatus::kCrcMismatch;
  payload_length_ = body;
  return FrameStatus::kPayload;
}

size_t encode_frame(const uint8_t* payload, size_t length, uint8_t* out, size_t capacity) {
  if (length > kMaxPayload) return 0;
  uint8_t raw[kMaxDecodedFrame];
  for (size_t i = 0; i < length; ++i) raw[i] = payload[i];
  const uint16_t crc = crc16_ccitt_false(payload, length);
  raw[length] = static_cast<uint8_t>(crc & 0xFF);
  raw[length + 1] = static_cast<uint8_t>(crc >> 8);
  if (capacity < 1) return 0;
  const size_t encoded = cobs_encode(raw, length + kCrcSize, out, capacity - 1);
  if (encoded == 0) return 0;
  out[encoded] = 0;
  return encoded + 1;
}

}  // namespace rig
