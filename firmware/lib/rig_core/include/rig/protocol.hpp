// The protocol layer (proto/README.md): frames on the link, nanopb decoding of each request,
// dispatch onto one operation of the rig layer (rig/rig.hpp), and the encoding of everything the
// board sends. Every answer and every telemetry message is built here, from the rig's state as
// it is after the request (protocol_answers.cpp), so the rig layer never sees a wire type.
//
// Order on the wire: a request's answer goes out before the telemetry the request caused (held
// in a deferred queue meanwhile); a refused frame's FrameError before the fault it latches.
// A message that does not fit its queue is dropped whole (Status.dropped_frames counts it).
#pragma once

#include <cstddef>
#include <cstdint>

#include "rig.pb.h"
#include "rig/config.hpp"
#include "rig/framing.hpp"
#include "rig/hal.hpp"
#include "rig/ring_buffer.hpp"
#include "rig/rig.hpp"

namespace rig {

class Protocol final : public RigEvents {
 public:
  // `rig` may be constructed after the protocol (the board's does, as it reports to this one);
  // nothing here touches it before receive().
  Protocol(Clock& clock, ByteStream& link, Rig& rig, const char* board_id);

  // Reads what the link holds (at most the receive ring's free space) and handles up to
  // kMaxFramesPerPoll complete frames.
  void receive(uint32_t now_ms);
  // Hands queued frames to the link as far as it takes them.
  void flush();
  uint32_t dropped_frames() const { return dropped_frames_; }

  // RigEvents: telemetry.
  void fault_raised(Fault cause, uint32_t now_ms) override;
  void link_lost(uint32_t now_ms) override;
  void playback_changed(PlaybackState state, uint32_t now_ms) override;
  void point_commanded(const PointCommand& point, uint32_t now_ms) override;

 private:
  // What a request's handling leaves for its answer besides the rig's state.
  struct Outcome {
    rig_ErrorCode error = rig_ErrorCode_OK;
    ModelCheck check = ModelCheck::kOk;  // with ERR_MODEL_REJECTED
    pb_size_t body = 0;                  // the Response body (0: none)
    bool clamped = false;                // DigitsApplied.clamped
    TargetSolution target;               // TargetSolved
  };

  void read_link();
  void handle_frame(FrameStatus status, uint32_t now_ms);
  void dispatch(uint32_t now_ms);

  // Decoding: each request's wire form into the rig layer's types, then the operation.
  rig_ErrorCode set_digits(const rig_SetDigits& request, bool* clamped);
  rig_ErrorCode set_target(const rig_SetTarget& request, TargetSolution* solution);
  rig_ErrorCode set_limits(const rig_SetLimits& request);
  rig_ErrorCode load_trajectory(const rig_LoadTrajectory& request);
  rig_ErrorCode load_digit_points(const rig_LoadDigitPoints& request);
  rig_ErrorCode store_trajectory(const rig_StoreTrajectory& request);
  UploadResult model_begin(const rig_ModelBegin& request);
  UploadResult model_chunk(const rig_ModelChunk& request);

  // Encoding (protocol_answers.cpp): the answer, and every message from the rig's state.
  void respond(const Outcome& outcome);
  void fill_info(rig_Info* info) const;
  void fill_status(rig_Status* status, uint32_t now_ms) const;
  void fill_digits(rig_DigitsApplied* digits, bool clamped) const;
  void fill_target(rig_TargetSolved* target, const TargetSolution& solution) const;
  void fill_upload(rig_ModelUpload* upload) const;
  void send_telemetry(rig_Telemetry& telemetry, uint32_t now_ms);
  void send_frame_error(rig_ErrorCode error, uint32_t seq, uint32_t bad_frames);
  void send(const rig_BoardMessage& message);
  bool queue_frame(const rig_BoardMessage& message, bool deferred);

  Clock& clock_;
  ByteStream& link_;
  Rig& rig_;
  const char* board_id_;

  RingBuffer<kRxRingSize> rx_;
  RingBuffer<kTxRingSize> tx_;
  // Telemetry caused by a request is held here while the request is dispatched, so the
  // response always goes out first.
  RingBuffer<kDeferredTelemetrySize> deferred_;
  bool dispatching_ = false;
  FrameAssembler assembler_;
  uint32_t dropped_frames_ = 0;

  // Message structs live here, not on the stack: they are the largest objects in a pass.
  rig_Request request_ = rig_Request_init_zero;
  rig_BoardMessage message_ = rig_BoardMessage_init_zero;
  uint8_t payload_[kMaxPayload] = {};
  uint8_t wire_[kMaxFrameOnWire] = {};
};

}  // namespace rig
