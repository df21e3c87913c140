// The HAL port doubles (port_fakes.hpp) plus helpers to speak the real protocol with nanopb.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <pb_decode.h>
#include <pb_encode.h>

#include "port_fakes.hpp"
#include "rig.pb.h"
#include "rig/framing.hpp"
#include "rig/hal.hpp"

namespace rig_test {

// A complete on-wire frame for a payload.
inline std::vector<uint8_t> frame(const std::vector<uint8_t>& payload) {
  uint8_t wire[rig::kMaxFrameOnWire];
  const size_t n = rig::encode_frame(payload.data(), payload.size(), wire, sizeof wire);
  return std::vector<uint8_t>(wire, wire + n);
}

inline std::vector<uint8_t> encode_request(const rig_Request& request) {
  uint8_t buffer[rig::kMaxPayload];
  pb_ostream_t stream = pb_ostream_from_buffer(buffer, sizeof buffer);
  if (!pb_encode(&stream, rig_Request_fields, &request)) return {};
  return std::vector<uint8_t>(buffer, buffer + stream.bytes_written);
}

inline std::vector<uint8_t> request_frame(const rig_Request& request) {
  return frame(encode_request(request));
}

// Splits the captured output into frames and decodes each as a BoardMessage; the test fails
// on anything that is not a valid frame.
inline std::vector<rig_BoardMessage> decode_messages(const std::vector<uint8_t>& bytes) {
  std::vector<rig_BoardMessage> messages;
  rig::FrameAssembler assembler;
  for (uint8_t byte : bytes) {
    const rig::FrameStatus status = assembler.push(byte);
    if (status == rig::FrameStatus::kNone) continue;
    rig_BoardMessage message = rig_BoardMessage_init_zero;
    if (status == rig::FrameStatus::kPayload) {
      pb_istream_t stream = pb_istream_from_buffer(assembler.payload(), assembler.payload_length());
      if (!pb_decode(&stream, rig_BoardMessage_fields, &message)) message.which_kind = 0xFFFF;
    } else {
      message.which_kind = 0xFFFF;  // marks a board frame that did not decode
    }
    messages.push_back(message);
  }
  return messages;
}

}  // namespace rig_test
