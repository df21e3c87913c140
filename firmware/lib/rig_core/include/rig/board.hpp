// The board's main-loop object: the same on the Due and the virtual Due. begin() zeroes the
// outputs before anything else, then picks the model (a persisted upload if its slot checks
// out, else the compiled-in one) and starts the stored trajectory marked to play at power-up;
// poll() is one non-blocking
// pass: read the link, dispatch complete frames, watch the e-stop input and the link, step
// playback, flush replies, kick the watchdog.
#pragma once

#include <cstddef>
#include <cstdint>

#include "rig.pb.h"
#include "rig/config.hpp"
#include "rig/framing.hpp"
#include "rig/hal.hpp"
#include "rig/model.hpp"
#include "rig/playback.hpp"
#include "rig/ring_buffer.hpp"
#include "rig/safety.hpp"
#include "rig/store.hpp"
#include "rig/tlc5628.hpp"
#include "rig/trajectory.hpp"

namespace rig {

struct BoardConfig {
  const char* board_id = "due";  // Info.board_id, at most 15 characters
  DacConfig dac;                 // channel count, channel -> DAC output map, range bit
  uint32_t estop_debounce_ms = kDefaultEstopDebounceMs;
};

enum class ModelOrigin : uint8_t { kNone = 0, kCompiledIn = 1, kUploaded = 2, kPersisted = 3 };

class Board {
 public:
  Board(const Ports& ports, const ModelImage& compiled_in, const BoardConfig& config);

  void begin();
  void poll();
  // What a Vent request does (stop playback, all channels to 0), for a target shutting down.
  void vent() { on_vent(); }

  // Read-only views for the targets and tests.
  const uint8_t* outputs() const { return safety_.outputs(); }
  const SafetySupervisor& safety() const { return safety_; }
  const Player& player() const { return player_; }
  const Trajectory& trajectory() const { return trajectory_; }
  const Model& model() const { return model_; }
  ModelOrigin model_origin() const { return origin_; }
  uint32_t dropped_tx_frames() const { return dropped_tx_frames_; }

 private:
  // The model upload in progress (ModelBegin .. ModelCommit).
  struct Upload {
    bool active = false;
    uint8_t slot = kNoSlot;
    bool persist = false;
    uint32_t length = 0;
    uint32_t crc32 = 0;
    uint32_t received = 0;
    uint8_t id[kModelIdSize] = {};
  };

  void read_link();
  void handle_frame(FrameStatus status, uint32_t now);
  void dispatch(uint32_t now);
  void respond(rig_ErrorCode error);
  void watch_estop_input(uint32_t now);

  rig_ErrorCode on_set_digits(const rig_SetDigits& request);
  rig_ErrorCode on_set_target(const rig_SetTarget& request);
  rig_ErrorCode on_set_limits(const rig_SetLimits& request);
  rig_ErrorCode on_load_trajectory(const rig_LoadTrajectory& request);
  rig_ErrorCode on_load_digit_points(const rig_LoadDigitPoints& request);
  rig_ErrorCode on_store_trajectory(const rig_StoreTrajectory& request);
  rig_ErrorCode on_clear_boot_trajectory();
  rig_ErrorCode on_play(uint32_t now);
  rig_ErrorCode on_play_stored(uint32_t now);
  rig_ErrorCode on_clear_fault();
  rig_ErrorCode on_model_begin(const rig_ModelBegin& request);
  rig_ErrorCode on_model_chunk(const rig_ModelChunk& request);
  rig_ErrorCode on_model_commit();
  rig_ErrorCode on_model_revert();
  rig_ErrorCode reject_model(ModelCheck check);
  void on_vent();
  void latch_estop(uint32_t now);

  void select_boot_model();
  bool model_usable() const;
  // The loaded trajectory can be commanded: a digit trajectory of the board's channel count,
  // or targets with a usable model.
  bool trajectory_playable() const;
  // A digit (learned) trajectory is stored: replacing it takes an explicit request.
  bool store_holds_digits() const;
  void start_playback(uint32_t now);
  void command_point(uint32_t now);
  void finish_playback(PlaybackState state);
  void start_boot_trajectory(uint32_t now);

  void fill_info(rig_Info* info) const;
  void fill_status(rig_Status* status, uint32_t now) const;
  void fill_digits(rig_DigitsApplied* digits, bool clamped) const;
  void fill_upload(rig_ModelUpload* upload) const;
  void send_telemetry(rig_Telemetry& telemetry, uint32_t now);
  void send_frame_error(rig_ErrorCode error, uint32_t seq);
  void send(const rig_BoardMessage& message);
  bool queue_frame(const rig_BoardMessage& message, bool deferred);
  void flush_tx();

  Ports ports_;
  ModelImage compiled_in_;
  BoardConfig config_;
  Tlc5628 dac_;
  SafetySupervisor safety_;
  Store store_;
  Model model_;
  ModelOrigin origin_ = ModelOrigin::kNone;
  uint8_t model_slot_ = kNoSlot;  // the store slot the running model lies in (none: compiled in)
  Upload upload_;
  Trajectory trajectory_;
  PlaySettings play_settings_;
  bool from_store_ = false;  // the loaded trajectory is the stored one
  Player player_;
  bool watchdog_reset_ = false;

  // The e-stop input, debounced: `estop_active_` follows the raw level once it has held for
  // config_.estop_debounce_ms, except at power-up, where a pressed input counts at once.
  bool estop_active_ = false;
  bool estop_raw_ = false;
  uint32_t estop_raw_since_ms_ = 0;

  RingBuffer<kRxRingSize> rx_;
  RingBuffer<kTxRingSize> tx_;
  // Telemetry caused by a request is held here while the request is dispatched, so the
  // response always goes out first.
  RingBuffer<kDeferredTelemetrySize> deferred_;
  bool dispatching_ = false;
  FrameAssembler assembler_;
  uint32_t dropped_tx_frames_ = 0;

  // Message structs live here, not on the stack: they are the largest objects in a pass.
  rig_Request request_ = rig_Request_init_zero;
  rig_BoardMessage message_ = rig_BoardMessage_init_zero;
  uint8_t payload_[kMaxPayload] = {};
  uint8_t wire_[kMaxFrameOnWire] = {};
};

}  // namespace rig
