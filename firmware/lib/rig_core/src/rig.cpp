#include "rig/rig.hpp"

#include <cmath>
#include <cstring>
#include <limits>

namespace rig {

Rig::Rig(const Ports& ports, const ModelImage& compiled_in, const BoardConfig& config, RigEvents& events)
    : ports_(ports),
      config_(config),
      events_(events),
      dac_(ports.dac, config.dac),
      safety_(dac_, config.dac.channel_count),
      store_(ports.flash),
      uploader_(store_, compiled_in) {}

void Rig::begin() {
  const uint32_t now = ports_.clock.millis();
  safety_.begin(now);  // outputs to zero before anything else
  watchdog_reset_ = ports_.watchdog.caused_last_reset();
  if (watchdog_reset_) safety_.raise_fault(Fault::kWatchdog);
  // An e-stop held at power-up counts at once, without the debounce: no boot trajectory may
  // pressurise a valve, not even for the debounce time, while the button is down.
  if (ports_.estop.present() && ports_.estop.active()) {
    estop_raw_ = estop_active_ = true;
    estop_raw_since_ms_ = now;
    if (!safety_.faulted()) safety_.raise_fault(Fault::kEstop);
  }
  uploader_.select_boot_model(safety_.channel_count(), &running_);
  start_boot_trajectory(now);
}

void Rig::start_boot_trajectory(uint32_t now) {
  RecordSummary summary;
  const uint8_t* record = store_.trajectory(&summary);
  if (record == nullptr || !summary.options.boot) return;
  // A digit trajectory for another channel count cannot be commanded here: left in the store.
  if (summary.kind == TrajectoryKind::kDigits && summary.channels != safety_.channel_count()) return;
  if (!load_record(record, &trajectory_, &play_settings_)) return;  // standalone: no host attached
  from_store_ = true;
  if (safety_.faulted() || !trajectory_playable()) return;  // loaded, but waits for Play
  start_playback(now);
}

void Rig::update(uint32_t now) {
  watch_estop_input(now);
  if (safety_.check_link(now, player_.active() && player_.standalone())) {
    // The cause goes out before the playback change it forces (here and for faults), so a
    // client that stops reading at the playback change has already seen why.
    events_.link_lost(now);
    if (player_.active()) finish_playback(PlaybackState::kIdle);
  }
  switch (player_.step(now)) {
    case PlaybackEvent::kRest: safety_.vent(); break;
    case PlaybackEvent::kCommandPoint: command_point(now); break;
    case PlaybackEvent::kFinished: finish_playback(PlaybackState::kDone); break;
    case PlaybackEvent::kNone: break;
  }
}

void Rig::watch_estop_input(uint32_t now) {
  if (!ports_.estop.present()) return;
  const bool raw = ports_.estop.active();
  if (raw != estop_raw_) {
    estop_raw_ = raw;
    estop_raw_since_ms_ = now;
  }
  if (raw == estop_active_ || now - estop_raw_since_ms_ < config_.estop_debounce_ms) return;
  estop_active_ = raw;
  if (estop_active_) estop(now);
}

void Rig::note_request(uint32_t now) {
  safety_.note_good_frame();
  safety_.note_link_activity(now);
}

void Rig::stop_for_fault(Fault cause, uint32_t now) {
  events_.fault_raised(cause, now);
  if (player_.active()) finish_playback(PlaybackState::kIdle);
}

bool Rig::model_usable() const {
  return running_.model.loaded() && running_.model.channel_count() == safety_.channel_count();
}

bool Rig::trajectory_playable() const {
  if (trajectory_.kind() == TrajectoryKind::kDigits) return trajectory_.channels() == safety_.channel_count();
  return model_usable();
}

bool Rig::store_holds_digits() const {
  RecordSummary summary;
  return store_.trajectory(&summary) != nullptr && summary.kind == TrajectoryKind::kDigits;
}

Error Rig::set_digits(const uint8_t* digits, uint8_t count, bool* clamped) {
  if (count > safety_.channel_count()) return Error::kInvalid;
  if (safety_.faulted()) return Error::kFault;
  if (player_.active()) return Error::kBusy;
  uint8_t requested[kMaxChannels] = {};  // channels not given are set to 0
  std::memcpy(requested, digits, count);
  *clamped = safety_.apply(requested);
  safety_.clear_link_lost();
  if (player_.state() == PlaybackState::kDone) player_.reset();
  return Error::kOk;
}

Error Rig::set_target(const Point3& target, TargetSolution* solution) {
  const float xyz[3] = {target.x, target.y, target.z};
  for (float v : xyz) {
    if (!std::isfinite(v)) return Error::kInvalid;
  }
  if (safety_.faulted()) return Error::kFault;
  if (player_.active()) return Error::kBusy;
  if (!model_usable()) return Error::kNoModel;
  const InverseResult inverse = running_.model.inverse(xyz, safety_.max_digits());
  const bool limited = safety_.apply(inverse.digits);
  safety_.clear_link_lost();
  if (player_.state() == PlaybackState::kDone) player_.reset();
  solution->cluster = inverse.cluster;
  solution->clamped = inverse.clamped || limited;
  solution->predicted_error_mm = inverse.predicted_error_mm;
  return Error::kOk;
}

Error Rig::set_limits(const LimitsChange& change) {
  if (change.max_digit_count > safety_.channel_count()) return Error::kInvalid;
  const auto timeout_invalid = [](uint32_t ms) {
    return ms != 0 && (ms < kMinLinkTimeoutMs || ms > kMaxLinkTimeoutMs);
  };
  if (timeout_invalid(change.link_timeout_ms) || timeout_invalid(change.lease_ms)) return Error::kInvalid;
  // Taking a lease and ending it in one request says two opposite things.
  if (change.lease_ms != 0 && change.end_lease) return Error::kInvalid;
  for (uint8_t i = 0; i < change.max_digit_count; ++i) safety_.set_max_digit(i, change.max_digit[i]);
  if (change.link_timeout_ms != 0) safety_.set_link_timeout_ms(change.link_timeout_ms);
  if (change.end_lease) safety_.end_lease(LeaseEnd::kHost);
  if (change.lease_ms != 0) safety_.lease_link_timeout(change.lease_ms);
  return Error::kOk;
}

Error Rig::check_load(const LoadSettings& settings) const {
  if (settings.dwell_ms > kMaxDwellMs || settings.loops > kMaxLoops || settings.rest_ms > kMaxRestMs) {
    return Error::kInvalid;
  }
  if (player_.active()) return Error::kBusy;
  if (settings.start_at_boot && !store_.persistent()) return Error::kStorage;
  if (settings.start_at_boot && store_holds_digits()) return Error::kStoreOccupied;
  return Error::kOk;
}

Error Rig::finish_load(const LoadSettings& settings) {
  // Every chunk, appending or not, sets the playback settings: the last one sent wins.
  play_settings_.dwell_ms = settings.dwell_ms == 0 ? kDefaultDwellMs : settings.dwell_ms;
  play_settings_.loops = settings.loops == 0 ? 1 : settings.loops;
  play_settings_.rest_ms = settings.rest_ms;
  play_settings_.standalone = settings.standalone || settings.start_at_boot;
  player_.reset();
  from_store_ = false;
  if (settings.start_at_boot) {
    // The whole trajectory as loaded so far is stored (an appended list: after every chunk).
    StoreOptions options;
    options.boot = true;
    if (!store_.save_trajectory(trajectory_, play_settings_, options)) return Error::kStorage;
    from_store_ = true;
  }
  return Error::kOk;
}

Error Rig::load_waypoints(const Point3* points, size_t count, bool append, const LoadSettings& settings) {
  const Error refused = check_load(settings);
  if (refused != Error::kOk) return refused;
  if (count == 0) return Error::kInvalid;  // an empty chunk means nothing
  if (trajectory_.set_waypoints(points, count, append) != TrajectoryError::kOk) return Error::kInvalid;
  return finish_load(settings);
}

Error Rig::load_shape(const ShapeParams& params, const LoadSettings& settings) {
  const Error refused = check_load(settings);
  if (refused != Error::kOk) return refused;
  if (trajectory_.set_shape(params) != TrajectoryError::kOk) return Error::kInvalid;
  return finish_load(settings);
}

Error Rig::load_digit_points(const Point3* targets, const uint8_t* digits, size_t count, uint8_t channels,
                             bool append, const LoadSettings& settings) {
  if (count == 0 || channels != safety_.channel_count()) return Error::kInvalid;
  const Error refused = check_load(settings);
  if (refused != Error::kOk) return refused;
  if (trajectory_.set_digit_points(targets, digits, count, channels, append) != TrajectoryError::kOk) {
    return Error::kInvalid;
  }
  return finish_load(settings);
}

Error Rig::store_trajectory(const StoreRequest& request) {
  const StoreOptions& options = request.options;
  if (!valid_stored_name(options.name, kStoredNameSize)) return Error::kInvalid;
  if (options.learned) {
    const Learning& l = options.learning;
    const bool kept_in_range = l.passes == 0 ? l.kept_pass == 0 : l.kept_pass >= 1 && l.kept_pass <= l.passes;
    if (!kept_in_range || !std::isfinite(l.error_mean_mm) || !std::isfinite(l.error_max_mm) ||
        l.error_mean_mm < 0 || l.error_max_mm < l.error_mean_mm) {
      return Error::kInvalid;
    }
  }
  if (player_.active()) return Error::kBusy;
  if (!trajectory_.loaded()) return Error::kNoTrajectory;
  if (!store_.persistent()) return Error::kStorage;
  if (!request.replace && store_holds_digits()) return Error::kStoreOccupied;
  if (!store_.save_trajectory(trajectory_, play_settings_, options)) return Error::kStorage;
  from_store_ = true;
  return Error::kOk;
}

Error Rig::clear_stored_trajectory() {
  if (!store_.present()) return Error::kStorage;
  if (!store_.clear_trajectory()) return Error::kStorage;  // no write when none is stored
  from_store_ = false;
  return Error::kOk;
}

Error Rig::play(uint32_t now) {
  if (safety_.faulted()) return Error::kFault;
  if (!trajectory_.loaded()) return Error::kNoTrajectory;
  if (!trajectory_playable()) return Error::kNoModel;
  if (player_.state() == PlaybackState::kPlaying) return Error::kOk;
  if (player_.state() == PlaybackState::kDone) player_.reset();
  start_playing(now);
  return Error::kOk;
}

Error Rig::play_stored(uint32_t now) {
  if (safety_.faulted()) return Error::kFault;
  if (player_.active()) return Error::kBusy;
  RecordSummary summary;
  const uint8_t* record = store_.trajectory(&summary);
  if (record == nullptr) return Error::kNoTrajectory;
  if (summary.kind == TrajectoryKind::kDigits && summary.channels != safety_.channel_count()) {
    return Error::kInvalid;
  }
  if (summary.kind == TrajectoryKind::kTargets && !model_usable()) return Error::kNoModel;
  if (!load_record(record, &trajectory_, &play_settings_)) return Error::kNoTrajectory;
  from_store_ = true;
  player_.reset();
  start_playing(now);
  return Error::kOk;
}

void Rig::start_playing(uint32_t now) {
  safety_.clear_link_lost();
  events_.playback_changed(PlaybackState::kPlaying, now);
  start_playback(now);
}

void Rig::start_playback(uint32_t now) {
  switch (player_.play(now, trajectory_.point_count(), play_settings_)) {
    case PlaybackEvent::kRest: safety_.vent(); break;  // every loop starts from rest, vented
    case PlaybackEvent::kCommandPoint: command_point(now); break;
    default: break;  // resumed: the held point (or the rest) goes on
  }
}

void Rig::pause(uint32_t now) {
  if (player_.state() != PlaybackState::kPlaying) return;
  player_.pause(now);
  events_.playback_changed(PlaybackState::kPaused, now);
}

void Rig::stop() {
  vent();
  player_.reset();
}

void Rig::vent() {
  if (player_.active()) finish_playback(PlaybackState::kIdle);
  safety_.vent();
}

void Rig::estop(uint32_t now) {
  if (!safety_.faulted()) {  // a fault already latched (every output at 0) keeps its first cause
    safety_.raise_fault(Fault::kEstop);  // latch and vent
    events_.fault_raised(Fault::kEstop, now);
  }
  if (player_.active()) finish_playback(PlaybackState::kIdle);
}

Error Rig::clear_fault() {
  // The e-stop input still pressed keeps the fault: clearing it must take a hand on the button.
  if (estop_active_) return Error::kFault;
  safety_.clear_fault();
  safety_.clear_link_lost();
  return Error::kOk;
}

UploadResult Rig::model_begin(const UploadBegin& request) {
  if (player_.active()) return UploadResult{Error::kBusy};
  return uploader_.begin(request, running_.slot);
}

UploadResult Rig::model_chunk(const UploadChunk& chunk) {
  // Without an upload the chunk is refused as incomplete, playing or not (as the uploader does).
  if (player_.active() && uploader_.active()) return UploadResult{Error::kBusy};
  return uploader_.chunk(chunk);
}

UploadResult Rig::model_commit() {
  // An incomplete upload is refused as such, playing or not (as the uploader does).
  if (player_.active() && uploader_.complete()) return UploadResult{Error::kBusy};
  return uploader_.commit(safety_.channel_count(), safety_.max_digits(), &running_);
}

UploadResult Rig::model_revert() {
  if (player_.active()) return UploadResult{Error::kBusy};
  return uploader_.revert(&running_);
}

void Rig::command_point(uint32_t now) {
  PointCommand point;
  point.index = player_.index();
  point.loop = player_.loop();
  point.target = trajectory_.point(player_.index());
  if (trajectory_.kind() == TrajectoryKind::kDigits) {
    // The learned command as it is, no model: only the limits of now apply (clamped, flagged).
    uint8_t requested[kMaxChannels] = {};
    std::memcpy(requested, trajectory_.digits(player_.index()), trajectory_.channels());
    point.clamped = safety_.apply(requested);
    point.predicted_error_mm = std::numeric_limits<float>::quiet_NaN();  // no prediction
  } else {
    const float target[3] = {point.target.x, point.target.y, point.target.z};
    const InverseResult inverse = running_.model.inverse(target, safety_.max_digits());
    const bool limited = safety_.apply(inverse.digits);
    point.cluster = inverse.cluster;
    point.predicted_error_mm = inverse.predicted_error_mm;
    point.clamped = inverse.clamped || limited;
  }
  events_.point_commanded(point, now);
}

void Rig::finish_playback(PlaybackState state) {
  if (state == PlaybackState::kIdle) player_.stop();
  safety_.vent();
  // A lease held while a standalone playback ran was taken for that playback (a host that
  // raised the timeout, then went away while the board played on, cannot end it itself).
  if (player_.standalone()) safety_.end_lease(LeaseEnd::kPlaybackEnd);
  events_.playback_changed(player_.state(), ports_.clock.millis());
}

}  // namespace rig
