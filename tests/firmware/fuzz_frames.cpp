// libFuzzer target: the board's frame assembler and dispatcher fed arbitrary input.
//
// The input is a sequence of records [mode][length][length bytes]: an even mode sends the bytes
// as they are (raw link noise, partial or corrupt frames), an odd mode wraps them as a correctly
// framed payload (COBS + CRC), so the fuzzer reaches the protobuf decoder and the handlers, not
// only the framing. After each record the board is polled until it has read everything.
//
// Checked, besides no crash and no sanitizer report:
// - every byte the board sends is a valid frame holding a decodable BoardMessage;
// - a record that got no OK response (everything in it rejected, or no complete frame) leaves
//   the DAC outputs as they were, except that a latched fault (too many bad frames) may vent
//   them to 0. The clock stands still, so no link timeout or playback step changes them.
//
// Build and run: scripts/fuzz-frames (make test runs a fixed number of inputs; the long run is
// benchmarks/bench_fuzz.sh).
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

#include "board_fakes.hpp"
#include "rig/board.hpp"
#include "rig/model_image.hpp"

namespace {

constexpr uint16_t kUndecodable = 0xFFFF;  // decode_messages' marker for a bad board frame

struct FuzzRig {
  rig_test::FakePorts fakes;
  rig::BoardConfig config;
  rig::Board board{fakes.ports(), rig::compiled_in_model(), config};
};

[[noreturn]] void fail(const char* what) {
  std::fprintf(stderr, "fuzz_frames: %s\n", what);
  std::abort();
}

bool all_vented(const std::vector<int>& outputs) {
  for (int code : outputs) {
    if (code != 0) return false;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // A fresh board per input keeps runs independent (the harness may allocate; the board not).
  auto rig = std::make_unique<FuzzRig>();
  rig->fakes.clock.now = 1000;
  rig->board.begin();

  size_t pos = 0;
  while (pos < size) {
    const uint8_t mode = data[pos++];
    size_t length = pos < size ? data[pos++] : 0;
    if (length > size - pos) length = size - pos;
    const std::vector<uint8_t> chunk(data + pos, data + pos + length);
    pos += length;

    const std::vector<int> before = rig->fakes.dac.outputs();
    const size_t replies_from = rig->fakes.link.output.size();
    rig->fakes.link.send((mode & 1) ? rig_test::frame(chunk) : chunk);
    // Each pass reads a bounded amount; a few more passes than the input needs.
    for (int pass = 0; pass < 64 && !rig->fakes.link.input.empty(); ++pass) rig->board.poll();
    rig->board.poll();
    rig->board.poll();
    if (!rig->fakes.link.input.empty()) fail("board stopped reading its link");

    const std::vector<uint8_t> replies(rig->fakes.link.output.begin() + replies_from,
                                       rig->fakes.link.output.end());
    bool accepted = false;
    for (const rig_BoardMessage& message : rig_test::decode_messages(replies)) {
      if (message.which_kind == kUndecodable) fail("board sent an undecodable frame");
      if (message.which_kind == rig_BoardMessage_response_tag &&
          message.kind.response.error == rig_ErrorCode_OK) {
        accepted = true;
      }
    }
    if (accepted) continue;
    const std::vector<int> after = rig->fakes.dac.outputs();
    if (after != before && !(rig->board.safety().faulted() && all_vented(after))) {
      fail("a rejected input changed a DAC output");
    }
  }
  return 0;
}
