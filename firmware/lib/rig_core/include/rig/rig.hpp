// The rig layer: what the board does, apart from how it is asked. It owns the safety supervisor
// (the only writer of the DAC), the e-stop input, the loaded trajectory and its playback, targets
// through the model, the stored trajectory, the link-timeout lease and the model upload
// (rig/model_uploader.hpp). It knows no protobuf: rig/protocol.hpp decodes a request into the
// core types below, calls one operation, and builds the answer from this layer's state. What
// happens on the rig's own account (a fault, a lost link, a playback change, a point commanded)
// goes to a RigEvents observer: the protocol layer, which sends it as telemetry.
//
// Every operation checks its arguments first (Error::kInvalid), then the board's state (fault,
// busy, model, storage), and changes nothing when it refuses.
#pragma once

#include <cstddef>
#include <cstdint>

#include "rig/config.hpp"
#include "rig/error.hpp"
#include "rig/hal.hpp"
#include "rig/model.hpp"
#include "rig/model_image.hpp"
#include "rig/model_uploader.hpp"
#include "rig/playback.hpp"
#include "rig/safety.hpp"
#include "rig/store.hpp"
#include "rig/tlc5628.hpp"
#include "rig/trajectory.hpp"
#include "rig/trajectory_record.hpp"

namespace rig {

struct BoardConfig {
  const char* board_id = "due";  // Info.board_id, at most 15 characters
  DacConfig dac;                 // channel count, channel -> DAC output map, range bit
  uint32_t estop_debounce_ms = kDefaultEstopDebounceMs;
};

// A point the playback commanded, as its telemetry reports it (the outputs are the DAC's).
struct PointCommand {
  uint32_t index = 0;
  uint32_t loop = 0;
  Point3 target{0, 0, 0};
  uint8_t cluster = 0;             // 0 for a digit trajectory
  bool clamped = false;            // the inverse's bounds or a limit stopped it
  float predicted_error_mm = 0;    // NaN for a digit trajectory (no model)
};

// What the rig reports on its own account, each with the board time it happened.
class RigEvents {
 public:
  virtual void fault_raised(Fault cause, uint32_t now_ms) = 0;
  virtual void link_lost(uint32_t now_ms) = 0;
  virtual void playback_changed(PlaybackState state, uint32_t now_ms) = 0;
  virtual void point_commanded(const PointCommand& point, uint32_t now_ms) = 0;

 protected:
  ~RigEvents() = default;
};

// SetTarget's answer besides the outputs.
struct TargetSolution {
  uint8_t cluster = 0;
  bool clamped = false;
  float predicted_error_mm = 0;
};

// A SetLimits request: channels past max_digit_count keep their limits; 0 leaves a timeout as
// it is (no lease for lease_ms).
struct LimitsChange {
  const uint8_t* max_digit = nullptr;
  uint8_t max_digit_count = 0;
  uint32_t link_timeout_ms = 0;
  uint32_t lease_ms = 0;
  bool end_lease = false;
};

// How a loaded trajectory plays: 0 means the default dwell (kDefaultDwellMs) and one loop.
struct LoadSettings {
  uint32_t dwell_ms = 0;
  uint32_t loops = 0;
  uint32_t rest_ms = 0;
  bool standalone = false;     // link loss does not stop it
  bool start_at_boot = false;  // stored, and played standalone after every reset
};

// A StoreTrajectory request: the options stored with it, and whether it may replace a stored
// digit trajectory.
struct StoreRequest {
  StoreOptions options;
  bool replace = false;
};

class Rig {
 public:
  // `events` must outlive the rig; it is not called before begin().
  Rig(const Ports& ports, const ModelImage& compiled_in, const BoardConfig& config, RigEvents& events);

  // Zeroes the outputs before anything else, notes a watchdog reset and an e-stop held at
  // power-up (both latch a fault), picks the model and starts the stored trajectory marked to
  // play at power-up.
  void begin();
  // One pass: the e-stop input, link supervision, the playback's next step.
  void update(uint32_t now_ms);

  // The link as the protocol layer sees it: a request decoded (activity, and the bad-frame run
  // ends), or a frame it refused. A refused frame is counted; `answer(bad_frames_total)` then
  // sends the refusal, before the fault the kBadFramesToFault-th refusal in a row latches has
  // its effects (telemetry, a playback stopped), so a host reads why first.
  void note_request(uint32_t now_ms);
  template <typename Answer>
  void note_bad_frame(uint32_t now_ms, Answer&& answer) {
    const bool raised = safety_.note_bad_frame();
    answer(safety_.bad_frames_total());
    if (raised) stop_for_fault(Fault::kBadFrames, now_ms);
  }

  // The requests, one operation each.
  Error set_digits(const uint8_t* digits, uint8_t count, bool* clamped);  // channels past count: 0
  Error set_target(const Point3& target, TargetSolution* solution);
  Error set_limits(const LimitsChange& change);
  Error load_waypoints(const Point3* points, size_t count, bool append, const LoadSettings& settings);
  Error load_shape(const ShapeParams& params, const LoadSettings& settings);
  // `count` points of `channels` digits each, point by point.
  Error load_digit_points(const Point3* targets, const uint8_t* digits, size_t count, uint8_t channels,
                          bool append, const LoadSettings& settings);
  Error store_trajectory(const StoreRequest& request);
  Error clear_stored_trajectory();
  Error play(uint32_t now_ms);
  Error play_stored(uint32_t now_ms);
  void pause(uint32_t now_ms);
  void stop();                  // stop playback (back to point 0) and vent
  void vent();                  // stop playback and vent
  void estop(uint32_t now_ms);  // latch Fault::kEstop (vented) and stop playback
  Error clear_fault();
  UploadResult model_begin(const UploadBegin& request);
  UploadResult model_chunk(const UploadChunk& chunk);
  UploadResult model_commit();
  UploadResult model_revert();

  // The state the answers and telemetry are built from.
  const SafetySupervisor& safety() const { return safety_; }
  const Player& player() const { return player_; }
  const Trajectory& trajectory() const { return trajectory_; }
  const PlaySettings& play_settings() const { return play_settings_; }
  bool from_store() const { return from_store_ && trajectory_.loaded(); }  // the loaded one is the stored one
  const Model& model() const { return running_.model; }
  ModelOrigin model_origin() const { return running_.origin; }
  const ModelUploader& uploader() const { return uploader_; }
  const Store& store() const { return store_; }
  bool watchdog_reset() const { return watchdog_reset_; }
  bool estop_input_present() const { return ports_.estop.present(); }
  bool estop_input_active() const { return estop_active_; }  // debounced

 private:
  void watch_estop_input(uint32_t now_ms);
  void stop_for_fault(Fault cause, uint32_t now_ms);
  bool model_usable() const;
  // The loaded trajectory can be commanded: a digit trajectory of the board's channel count,
  // or targets with a usable model.
  bool trajectory_playable() const;
  // A digit (learned) trajectory is stored: replacing it takes an explicit request.
  bool store_holds_digits() const;
  Error check_load(const LoadSettings& settings) const;
  Error finish_load(const LoadSettings& settings);
  void start_playing(uint32_t now_ms);
  void start_playback(uint32_t now_ms);
  void command_point(uint32_t now_ms);
  void finish_playback(PlaybackState state);
  void start_boot_trajectory(uint32_t now_ms);

  Ports ports_;
  BoardConfig config_;
  RigEvents& events_;
  Tlc5628 dac_;
  SafetySupervisor safety_;
  Store store_;
  ModelUploader uploader_;
  RunningModel running_;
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
};

}  // namespace rig
