#include "rig/cobs.hpp"

namespace rig {

size_t cobs_encode(const uint8_t* data, size_t length, uint8_t* out, size_t capacity) {
  if (capacity < cobs_max_encoded(length)) return 0;
  size_t code_index = 0;
  size_t write = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < length; ++i) {
    if (data[i] == 0) {
      out[code_index] = code;
      code_index = write++;
      code = 1;
      continue;
    }
    out[write++] = data[i];
    if (++code == 0xFF) {
      out[code_index] = code;
      code_index = write++;
      code = 1;
    }
  }
  out[code_index] = code;
  return write;
}

bool cobs_decode(const uint8_t* data, size_t length, uint8_t* out, size_t capacity,
                 size_t* decoded_length) {
  size_t read = 0;
  size_t write = 0;
  while (read < length) {
    const uint8_t code = data[read++];
    if (code == 0) return false;
    const size_t run = static_cast<size_t>(code) - 1;
    if (read + run > length) return false;  // truncated: the block ends inside a run
    if (write + run > capacity) return false;
    for (size_t i = 0; i < run; ++i) {
      if (data[read] == 0) return false;
      out[write++] = data[read++];
    }
    // A code below 0xFF stands for a zero, except the implicit one after the last block.
    if (code != 0xFF && read < length) {
      if (write >= capacity) return false;
      out[write++] = 0;
    }
  }
  *decoded_length = write;
  return true;
}

}  // namespace rig
