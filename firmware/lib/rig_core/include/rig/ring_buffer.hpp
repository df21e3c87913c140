// A fixed-capacity byte FIFO (single producer, single consumer, same thread): the receive
// side buffers what the link delivered until the frame assembler takes it; the transmit side
// holds frames a slow link has not accepted yet.
#pragma once

#include <cstddef>
#include <cstdint>

namespace rig {

template <size_t Capacity>
class RingBuffer {
 public:
  size_t size() const { return count_; }
  size_t free_space() const { return Capacity - count_; }
  bool empty() const { return count_ == 0; }

  // All or nothing: returns false (and stores nothing) when `length` bytes do not fit.
  bool push(const uint8_t* data, size_t length) {
    if (length > free_space()) return false;
    for (size_t i = 0; i < length; ++i) {
      buffer_[(head_ + count_) % Capacity] = data[i];
      ++count_;
    }
    return true;
  }

  bool pop(uint8_t* byte) {
    if (count_ == 0) return false;
    *byte = buffer_[head_];
    head_ = (head_ + 1) % Capacity;
    --count_;
    return true;
  }

  // The longest contiguous run starting at the oldest byte (for a write without copying).
  size_t contiguous(const uint8_t** data) const {
    *data = &buffer_[head_];
    const size_t to_end = Capacity - head_;
    return count_ < to_end ? count_ : to_end;
  }

  void discard(size_t length) {
    if (length > count_) length = count_;
    head_ = (head_ + length) % Capacity;
    count_ -= length;
  }

 private:
  uint8_t buffer_[Capacity] = {};
  size_t head_ = 0;
  size_t count_ = 0;
};

}  // namespace rig
