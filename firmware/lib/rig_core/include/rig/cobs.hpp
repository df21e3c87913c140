// Consistent Overhead Byte Stuffing: removes every 0x00 from a block so 0x00 can delimit
// frames. Encoding n bytes takes at most n + ceil(n / 254) bytes (at least 1).
#pragma once

#include <cstddef>
#include <cstdint>

namespace rig {

constexpr size_t cobs_max_encoded(size_t length) { return length + length / 254 + 1; }

// Returns the encoded length, or 0 when `capacity` is too small. No delimiter is written.
size_t cobs_encode(const uint8_t* data, size_t length, uint8_t* out, size_t capacity);

// Decodes one frame body (without its delimiter). Returns false when the block is not valid
// COBS (a 0x00 inside, or a code byte pointing past the end: a truncated frame) or when the
// output does not fit `capacity`.
bool cobs_decode(const uint8_t* data, size_t length, uint8_t* out, size_t capacity,
                 size_t* decoded_length);

}  // namespace rig
