#include "rig/board.hpp"

#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>

#include <pb_decode.h>
#include <pb_encode.h>

#include "rig/crc32.hpp"
#include "rig/trajectory_record.hpp"

namespace rig {
namespace {

// The wire's enums against the core's mirrors: wire_enums.cpp.
// The stored trajectory's bounds are the wire's: a name and a model id fit their fields, and a
// digit point carries one byte per channel.
static_assert(sizeof(rig_StoreTrajectory{}.name) == kStoredNameSize &&
                  sizeof(rig_StoredTrajectory{}.name) == kStoredNameSize,
              "stored names are kStoredNameSize bytes (rig.options)");
static_assert(sizeof(rig_Learning{}.model_id.bytes) == kModelIdSize, "a model id is 16 bytes");
static_assert(sizeof(rig_DigitPoint{}.digits.bytes) == kMaxChannels, "one digit byte per channel");
static_assert(sizeof(rig_ModelChunk{}.data.bytes) == kFlashPageSize,
              "a model chunk is one flash page (rig.options)");
// Every request and every board message fits one frame's payload: nanopb's generated bounds
// (from rig.options) against the framing's buffers, so growing a message cannot overflow them.
static_assert(rig_Request_size <= kMaxPayload, "a Request no longer fits kMaxPayload");
static_assert(rig_BoardMessage_size <= kMaxPayload, "a BoardMessage no longer fits kMaxPayload");

void copy_string(char* out, size_t capacity, const char* text) {
  size_t i = 0;
  for (; text != nullptr && text[i] != '\0' && i + 1 < capacity; ++i) out[i] = text[i];
  out[i] = '\0';
}

Point3 to_point(const rig_Vec3& v) { return Point3{v.x, v.y, v.z}; }
rig_Vec3 to_vec3(const Point3& p) { return rig_Vec3{p.x, p.y, p.z}; }

rig_ErrorCode frame_error_code(FrameStatus status) {
  switch (status) {
    case FrameStatus::kCrcMismatch: return rig_ErrorCode_ERR_CRC;
    case FrameStatus::kOversize: return rig_ErrorCode_ERR_OVERSIZE;
    default: return rig_ErrorCode_ERR_DECODE;
  }
}

}  // namespace

Board::Board(const Ports& ports, const ModelImage& compiled_in, const BoardConfig& config)
    : ports_(ports),
      compiled_in_(compiled_in),
      config_(config),
      dac_(ports.dac, config.dac),
      safety_(dac_, config.dac.channel_count),
      store_(ports.flash) {}

void Board::begin() {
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
  select_boot_model();
  start_boot_trajectory(now);
  ports_.watchdog.kick();
}

void Board::select_boot_model() {
  // A persisted upload runs if its record names a slot whose bytes still have the recorded
  // CRC and pass every check; anything else (none, a torn upload, a board with other channels)
  // falls back to the compiled-in model.
  const Store::BootRecord record = store_.boot_record();
  if (record.slot != kNoSlot && record.length <= kModelCapacity) {
    const uint8_t* slot = store_.slot(record.slot);
    if (slot != nullptr && crc32(slot, record.length) == record.crc32) {
      Model persisted(ModelImage{slot, record.length});
      if (persisted.loaded() && persisted.channel_count() == safety_.channel_count()) {
        model_ = persisted;
        origin_ = ModelOrigin::kPersisted;
        model_slot_ = record.slot;
        return;
      }
    }
  }
  model_ = Model(compiled_in_);
  origin_ = model_.loaded() ? ModelOrigin::kCompiledIn : ModelOrigin::kNone;
  model_slot_ = kNoSlot;
}

void Board::start_boot_trajectory(uint32_t now) {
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

void Board::poll() {
  const uint32_t now = ports_.clock.millis();
  read_link();
  for (int frames = 0; frames < kMaxFramesPerPoll && !rx_.empty();) {
    uint8_t byte = 0;
    rx_.pop(&byte);
    const FrameStatus status = assembler_.push(byte);
    if (status == FrameStatus::kNone) continue;
    handle_frame(status, now);
    ++frames;
  }
  watch_estop_input(now);
  if (safety_.check_link(now, player_.active() && player_.standalone())) {
    // The cause goes out before the playback change it forces (here and for faults), so a
    // client that stops reading at the playback change has already seen why.
    rig_Telemetry telemetry = rig_Telemetry_init_zero;
    telemetry.which_event = rig_Telemetry_link_lost_tag;
    telemetry.event.link_lost = true;
    send_telemetry(telemetry, now);
    if (player_.active()) finish_playback(PlaybackState::kIdle);
  }
  switch (player_.step(now)) {
    case PlaybackEvent::kRest: safety_.vent(); break;
    case PlaybackEvent::kCommandPoint: command_point(now); break;
    case PlaybackEvent::kFinished: finish_playback(PlaybackState::kDone); break;
    case PlaybackEvent::kNone: break;
  }
  flush_tx();
  ports_.watchdog.kick();
}

void Board::watch_estop_input(uint32_t now) {
  if (!ports_.estop.present()) return;
  const bool raw = ports_.estop.active();
  if (raw != estop_raw_) {
    estop_raw_ = raw;
    estop_raw_since_ms_ = now;
  }
  if (raw == estop_active_ || now - estop_raw_since_ms_ < config_.estop_debounce_ms) return;
  estop_active_ = raw;
  if (estop_active_) latch_estop(now);
}

void Board::read_link() {
  uint8_t chunk[64];
  // Bounded: at most the ring's free space per pass, so a flooding host cannot starve the loop.
  while (rx_.free_space() > 0) {
    const size_t want = rx_.free_space() < sizeof chunk ? rx_.free_space() : sizeof chunk;
    const size_t got = ports_.link.read(chunk, want);
    if (got == 0) break;
    rx_.push(chunk, got);
  }
}

void Board::handle_frame(FrameStatus status, uint32_t now) {
  uint32_t seq = 0;
  if (status == FrameStatus::kPayload) {
    request_ = rig_Request_init_zero;
    pb_istream_t stream = pb_istream_from_buffer(assembler_.payload(), assembler_.payload_length());
    if (pb_decode(&stream, rig_Request_fields, &request_)) {
      safety_.note_good_frame();
      safety_.note_link_activity(now);
      dispatch(now);
      return;
    }
    status = FrameStatus::kBadEncoding;
    seq = request_.seq;  // fields decode in order: seq (field 1) is usually read before the error
  }
  const bool raised = safety_.note_bad_frame();
  send_frame_error(frame_error_code(status), seq);
  if (raised) {
    rig_Telemetry telemetry = rig_Telemetry_init_zero;
    telemetry.which_event = rig_Telemetry_fault_raised_tag;
    telemetry.event.fault_raised = rig_FaultCause_FAULT_BAD_FRAMES;
    send_telemetry(telemetry, now);
    if (player_.active()) finish_playback(PlaybackState::kIdle);
  }
}

void Board::dispatch(uint32_t now) {
  dispatching_ = true;
  message_ = rig_BoardMessage_init_zero;
  message_.which_kind = rig_BoardMessage_response_tag;
  rig_Response& response = message_.kind.response;
  rig_ErrorCode error = rig_ErrorCode_OK;
  pb_size_t body = 0;  // the response body filled from the board state after the request
  switch (request_.which_body) {
    case rig_Request_get_info_tag:
      body = rig_Response_info_tag;
      break;
    case rig_Request_set_digits_tag:
      error = on_set_digits(request_.body.set_digits);
      break;
    case rig_Request_set_target_tag:
      error = on_set_target(request_.body.set_target);
      break;
    case rig_Request_vent_tag:
      on_vent();
      fill_digits(&response.body.digits, false);
      response.which_body = rig_Response_digits_tag;
      break;
    case rig_Request_clear_fault_tag:
      error = on_clear_fault();
      body = rig_Response_status_tag;
      break;
    case rig_Request_set_limits_tag:
      error = on_set_limits(request_.body.set_limits);
      body = rig_Response_info_tag;
      break;
    case rig_Request_load_trajectory_tag:
      error = on_load_trajectory(request_.body.load_trajectory);
      body = rig_Response_status_tag;
      break;
    case rig_Request_load_digit_points_tag:
      error = on_load_digit_points(request_.body.load_digit_points);
      body = rig_Response_status_tag;
      break;
    case rig_Request_store_trajectory_tag:
      error = on_store_trajectory(request_.body.store_trajectory);
      body = rig_Response_info_tag;
      break;
    case rig_Request_play_stored_tag:
      error = on_play_stored(now);
      body = rig_Response_status_tag;
      break;
    case rig_Request_clear_boot_trajectory_tag:
      error = on_clear_boot_trajectory();
      body = rig_Response_status_tag;
      break;
    case rig_Request_play_tag:
      error = on_play(now);
      body = rig_Response_status_tag;
      break;
    case rig_Request_pause_tag:
      if (player_.state() == PlaybackState::kPlaying) {
        player_.pause(now);
        rig_Telemetry telemetry = rig_Telemetry_init_zero;
        telemetry.which_event = rig_Telemetry_playback_tag;
        telemetry.event.playback = rig_PlaybackState_PLAYBACK_PAUSED;
        send_telemetry(telemetry, now);
      }
      body = rig_Response_status_tag;
      break;
    case rig_Request_stop_tag:
      on_vent();
      player_.reset();
      body = rig_Response_status_tag;
      break;
    case rig_Request_get_status_tag:
      body = rig_Response_status_tag;
      break;
    case rig_Request_heartbeat_tag:
      break;
    case rig_Request_estop_tag:
      latch_estop(now);
      body = rig_Response_status_tag;
      break;
    case rig_Request_model_begin_tag:
      error = on_model_begin(request_.body.model_begin);
      body = rig_Response_upload_tag;
      break;
    case rig_Request_model_chunk_tag:
      error = on_model_chunk(request_.body.model_chunk);
      body = rig_Response_upload_tag;
      break;
    case rig_Request_model_commit_tag:
      error = on_model_commit();
      body = rig_Response_info_tag;
      break;
    case rig_Request_model_revert_tag:
      error = on_model_revert();
      body = rig_Response_info_tag;
      break;
    default:
      error = rig_ErrorCode_ERR_UNSUPPORTED;
      break;
  }
  if (body != 0) response.which_body = body;
  respond(error);
  dispatching_ = false;
  uint8_t byte = 0;
  while (deferred_.pop(&byte)) tx_.push(&byte, 1);  // fits: tx_ was checked when deferring
  flush_tx();
}

void Board::respond(rig_ErrorCode error) {
  // Digits and target bodies were filled by their handlers; the others are filled here from
  // the board state as it is after the request. On an error the body is empty.
  const uint32_t now = ports_.clock.millis();
  rig_Response& response = message_.kind.response;
  message_.which_kind = rig_BoardMessage_response_tag;
  response.seq = request_.seq;
  response.error = error;
  if (error != rig_ErrorCode_OK) {
    response.which_body = 0;
  } else if (response.which_body == rig_Response_info_tag) {
    fill_info(&response.body.info);
  } else if (response.which_body == rig_Response_status_tag) {
    fill_status(&response.body.status, now);
  } else if (response.which_body == rig_Response_upload_tag) {
    fill_upload(&response.body.upload);
  }
  send(message_);
}

bool Board::model_usable() const {
  return model_.loaded() && model_.channel_count() == safety_.channel_count();
}

bool Board::trajectory_playable() const {
  if (trajectory_.kind() == TrajectoryKind::kDigits) return trajectory_.channels() == safety_.channel_count();
  return model_usable();
}

bool Board::store_holds_digits() const {
  RecordSummary summary;
  return store_.trajectory(&summary) != nullptr && summary.kind == TrajectoryKind::kDigits;
}

rig_ErrorCode Board::on_set_digits(const rig_SetDigits& request) {
  if (request.digits_count > safety_.channel_count()) return rig_ErrorCode_ERR_INVALID;
  for (pb_size_t i = 0; i < request.digits_count; ++i) {
    if (request.digits[i] > 255) return rig_ErrorCode_ERR_INVALID;
  }
  if (safety_.faulted()) return rig_ErrorCode_ERR_FAULT;
  if (player_.active()) return rig_ErrorCode_ERR_BUSY;
  uint8_t requested[kMaxChannels] = {};  // channels not given are set to 0
  for (pb_size_t i = 0; i < request.digits_count; ++i) requested[i] = uint8_t(request.digits[i]);
  const bool clamped = safety_.apply(requested);
  safety_.clear_link_lost();
  if (player_.state() == PlaybackState::kDone) player_.reset();
  rig_Response& response = message_.kind.response;
  response.which_body = rig_Response_digits_tag;
  fill_digits(&response.body.digits, clamped);
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_set_target(const rig_SetTarget& request) {
  const float target[3] = {request.x, request.y, request.z};
  for (float v : target) {
    if (!std::isfinite(v)) return rig_ErrorCode_ERR_INVALID;
  }
  if (safety_.faulted()) return rig_ErrorCode_ERR_FAULT;
  if (player_.active()) return rig_ErrorCode_ERR_BUSY;
  if (!model_usable()) return rig_ErrorCode_ERR_NO_MODEL;
  const InverseResult inverse = model_.inverse(target, safety_.max_digits());
  const bool limited = safety_.apply(inverse.digits);
  safety_.clear_link_lost();
  if (player_.state() == PlaybackState::kDone) player_.reset();
  rig_Response& response = message_.kind.response;
  response.which_body = rig_Response_target_tag;
  response.body.target.cluster = inverse.cluster;
  response.body.target.digits_count = safety_.channel_count();
  for (uint8_t c = 0; c < safety_.channel_count(); ++c) {
    response.body.target.digits[c] = safety_.outputs()[c];
  }
  response.body.target.clamped = inverse.clamped || limited;
  response.body.target.predicted_error_mm = inverse.predicted_error_mm;
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_set_limits(const rig_SetLimits& request) {
  if (request.max_digit_count > safety_.channel_count()) return rig_ErrorCode_ERR_INVALID;
  for (pb_size_t i = 0; i < request.max_digit_count; ++i) {
    if (request.max_digit[i] > 255) return rig_ErrorCode_ERR_INVALID;
  }
  const auto timeout_invalid = [](uint32_t ms) {
    return ms != 0 && (ms < kMinLinkTimeoutMs || ms > kMaxLinkTimeoutMs);
  };
  if (timeout_invalid(request.link_timeout_ms) || timeout_invalid(request.link_timeout_lease_ms)) {
    return rig_ErrorCode_ERR_INVALID;
  }
  // Taking a lease and ending it in one request says two opposite things.
  if (request.link_timeout_lease_ms != 0 && request.end_link_timeout_lease) {
    return rig_ErrorCode_ERR_INVALID;
  }
  for (pb_size_t i = 0; i < request.max_digit_count; ++i) {
    safety_.set_max_digit(uint8_t(i), uint8_t(request.max_digit[i]));
  }
  if (request.link_timeout_ms != 0) safety_.set_link_timeout_ms(request.link_timeout_ms);
  if (request.end_link_timeout_lease) safety_.end_lease(LeaseEnd::kHost);
  if (request.link_timeout_lease_ms != 0) safety_.lease_link_timeout(request.link_timeout_lease_ms);
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_load_trajectory(const rig_LoadTrajectory& request) {
  // nanopb stores whatever number 0..255 arrived (rig_TrajectoryShape is uint8_t in every build,
  // so any value is defined; 256 and above fail to decode).
  if (request.shape < rig_TrajectoryShape_TRAJECTORY_WAYPOINTS ||
      request.shape > rig_TrajectoryShape_TRAJECTORY_LEMNISCATE ||
      request.dwell_ms > kMaxDwellMs || request.loops > kMaxLoops || request.rest_ms > kMaxRestMs) {
    return rig_ErrorCode_ERR_INVALID;
  }
  if (player_.active()) return rig_ErrorCode_ERR_BUSY;
  if (request.start_at_boot && !store_.persistent()) return rig_ErrorCode_ERR_STORAGE;
  if (request.start_at_boot && store_holds_digits()) return rig_ErrorCode_ERR_STORE_OCCUPIED;
  TrajectoryError error;
  if (request.shape == rig_TrajectoryShape_TRAJECTORY_WAYPOINTS) {
    if (request.waypoints_count == 0) return rig_ErrorCode_ERR_INVALID;  // an empty chunk means nothing
    Point3 points[sizeof request.waypoints / sizeof request.waypoints[0]];
    for (pb_size_t i = 0; i < request.waypoints_count; ++i) points[i] = to_point(request.waypoints[i]);
    error = trajectory_.set_waypoints(points, request.waypoints_count, request.append);
  } else {
    ShapeParams params;
    params.shape = static_cast<Shape>(request.shape);
    params.start = to_point(request.start);
    params.direction = to_point(request.direction);
    params.centre = to_point(request.centre);
    params.radius = request.radius;
    params.rotation_x_deg = request.rotation_x_deg;
    params.spacing = request.spacing;
    error = trajectory_.set_shape(params);
  }
  if (error != TrajectoryError::kOk) return rig_ErrorCode_ERR_INVALID;
  // Every message, appending or not, sets the playback settings: the last one sent wins.
  play_settings_.dwell_ms = request.dwell_ms == 0 ? kDefaultDwellMs : request.dwell_ms;
  play_settings_.loops = request.loops == 0 ? 1 : request.loops;
  play_settings_.rest_ms = request.rest_ms;
  play_settings_.standalone = request.standalone || request.start_at_boot;
  player_.reset();
  from_store_ = false;
  if (request.start_at_boot) {
    // The whole trajectory as loaded so far is stored (an appended list: after every chunk).
    StoreOptions options;
    options.boot = true;
    if (!store_.save_trajectory(trajectory_, play_settings_, options)) return rig_ErrorCode_ERR_STORAGE;
    from_store_ = true;
  }
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_load_digit_points(const rig_LoadDigitPoints& request) {
  if (request.dwell_ms > kMaxDwellMs || request.loops > kMaxLoops || request.rest_ms > kMaxRestMs ||
      request.points_count == 0) {
    return rig_ErrorCode_ERR_INVALID;
  }
  const uint8_t channels = safety_.channel_count();
  for (pb_size_t i = 0; i < request.points_count; ++i) {
    if (request.points[i].digits.size != channels) return rig_ErrorCode_ERR_INVALID;
  }
  if (player_.active()) return rig_ErrorCode_ERR_BUSY;
  constexpr size_t kChunk = sizeof request.points / sizeof request.points[0];
  Point3 targets[kChunk];
  uint8_t digits[kChunk * kMaxChannels];
  for (pb_size_t i = 0; i < request.points_count; ++i) {
    targets[i] = to_point(request.points[i].target);  // absent: (0, 0, 0), protobuf's default
    std::memcpy(digits + i * channels, request.points[i].digits.bytes, channels);
  }
  if (trajectory_.set_digit_points(targets, digits, request.points_count, channels, request.append) !=
      TrajectoryError::kOk) {
    return rig_ErrorCode_ERR_INVALID;
  }
  // As for waypoints, every chunk sets the playback settings: the last one sent wins.
  play_settings_.dwell_ms = request.dwell_ms == 0 ? kDefaultDwellMs : request.dwell_ms;
  play_settings_.loops = request.loops == 0 ? 1 : request.loops;
  play_settings_.rest_ms = request.rest_ms;
  play_settings_.standalone = request.standalone;
  player_.reset();
  from_store_ = false;
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_store_trajectory(const rig_StoreTrajectory& request) {
  StoreOptions options;
  options.boot = request.boot;
  std::memcpy(options.name, request.name, kStoredNameSize);
  if (!valid_stored_name(options.name, kStoredNameSize)) return rig_ErrorCode_ERR_INVALID;
  if (request.has_learned) {
    const rig_Learning& l = request.learned;
    const bool kept_in_range = l.passes == 0 ? l.kept_pass == 0 : l.kept_pass >= 1 && l.kept_pass <= l.passes;
    if ((l.model_id.size != 0 && l.model_id.size != kModelIdSize) || !kept_in_range ||
        !std::isfinite(l.error_mean_mm) || !std::isfinite(l.error_max_mm) || l.error_mean_mm < 0 ||
        l.error_max_mm < l.error_mean_mm) {
      return rig_ErrorCode_ERR_INVALID;
    }
    options.learned = true;
    std::memcpy(options.learning.model_id, l.model_id.bytes, l.model_id.size);
    options.learning.passes = l.passes;
    options.learning.kept_pass = l.kept_pass;
    options.learning.error_mean_mm = l.error_mean_mm;
    options.learning.error_max_mm = l.error_max_mm;
  }
  if (player_.active()) return rig_ErrorCode_ERR_BUSY;
  if (!trajectory_.loaded()) return rig_ErrorCode_ERR_NO_TRAJECTORY;
  if (!store_.persistent()) return rig_ErrorCode_ERR_STORAGE;
  if (!request.replace && store_holds_digits()) return rig_ErrorCode_ERR_STORE_OCCUPIED;
  if (!store_.save_trajectory(trajectory_, play_settings_, options)) return rig_ErrorCode_ERR_STORAGE;
  from_store_ = true;
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_clear_boot_trajectory() {
  if (!store_.present()) return rig_ErrorCode_ERR_STORAGE;
  if (!store_.clear_trajectory()) return rig_ErrorCode_ERR_STORAGE;  // no write when none is stored
  from_store_ = false;
  return rig_ErrorCode_OK;
}

void Board::start_playback(uint32_t now) {
  switch (player_.play(now, trajectory_.point_count(), play_settings_)) {
    case PlaybackEvent::kRest: safety_.vent(); break;  // every loop starts from rest, vented
    case PlaybackEvent::kCommandPoint: command_point(now); break;
    default: break;  // resumed: the held point (or the rest) goes on
  }
}

rig_ErrorCode Board::on_play(uint32_t now) {
  if (safety_.faulted()) return rig_ErrorCode_ERR_FAULT;
  if (!trajectory_.loaded()) return rig_ErrorCode_ERR_NO_TRAJECTORY;
  if (!trajectory_playable()) return rig_ErrorCode_ERR_NO_MODEL;
  if (player_.state() == PlaybackState::kPlaying) return rig_ErrorCode_OK;
  if (player_.state() == PlaybackState::kDone) player_.reset();
  safety_.clear_link_lost();
  rig_Telemetry telemetry = rig_Telemetry_init_zero;
  telemetry.which_event = rig_Telemetry_playback_tag;
  telemetry.event.playback = rig_PlaybackState_PLAYBACK_PLAYING;
  send_telemetry(telemetry, now);
  start_playback(now);
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_play_stored(uint32_t now) {
  if (safety_.faulted()) return rig_ErrorCode_ERR_FAULT;
  if (player_.active()) return rig_ErrorCode_ERR_BUSY;
  RecordSummary summary;
  const uint8_t* record = store_.trajectory(&summary);
  if (record == nullptr) return rig_ErrorCode_ERR_NO_TRAJECTORY;
  if (summary.kind == TrajectoryKind::kDigits && summary.channels != safety_.channel_count()) {
    return rig_ErrorCode_ERR_INVALID;
  }
  if (summary.kind == TrajectoryKind::kTargets && !model_usable()) return rig_ErrorCode_ERR_NO_MODEL;
  if (!load_record(record, &trajectory_, &play_settings_)) return rig_ErrorCode_ERR_NO_TRAJECTORY;
  from_store_ = true;
  player_.reset();
  safety_.clear_link_lost();
  rig_Telemetry telemetry = rig_Telemetry_init_zero;
  telemetry.which_event = rig_Telemetry_playback_tag;
  telemetry.event.playback = rig_PlaybackState_PLAYBACK_PLAYING;
  send_telemetry(telemetry, now);
  start_playback(now);
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_clear_fault() {
  // The e-stop input still pressed keeps the fault: clearing it must take a hand on the button.
  if (estop_active_) return rig_ErrorCode_ERR_FAULT;
  safety_.clear_fault();
  safety_.clear_link_lost();
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::reject_model(ModelCheck check) {
  upload_ = Upload{};  // any refusal ends the upload: the host starts again with ModelBegin
  message_.kind.response.model_check = static_cast<rig_ModelCheck>(check);
  return rig_ErrorCode_ERR_MODEL_REJECTED;
}

rig_ErrorCode Board::on_model_begin(const rig_ModelBegin& request) {
  if (request.model_id.size != kModelIdSize) return rig_ErrorCode_ERR_INVALID;
  if (player_.active()) return rig_ErrorCode_ERR_BUSY;
  if (!store_.present() || (request.persist && !store_.persistent())) return rig_ErrorCode_ERR_STORAGE;
  if (request.length < kModelImageHeaderSize) return reject_model(ModelCheck::kHeader);
  if (request.length > kModelCapacity) return reject_model(ModelCheck::kTooLarge);
  // The image goes into the slot the running model is not in; when that slot holds the
  // persisted model, its boot record is withdrawn first, so a reset during the upload boots the
  // compiled-in model rather than a half-written one.
  const Store::BootRecord record = store_.boot_record();
  uint8_t slot = model_slot_ == 0 ? 1 : 0;
  if (model_slot_ == kNoSlot && record.slot == 0) slot = 1;
  if (record.slot == slot && !store_.write_boot_record(kNoSlot, 0, 0)) return rig_ErrorCode_ERR_STORAGE;
  upload_ = Upload{};
  upload_.active = true;
  upload_.slot = slot;
  upload_.persist = request.persist;
  upload_.length = request.length;
  upload_.crc32 = request.crc32;
  std::memcpy(upload_.id, request.model_id.bytes, kModelIdSize);
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_model_chunk(const rig_ModelChunk& request) {
  if (!upload_.active) return reject_model(ModelCheck::kIncomplete);
  if (player_.active()) return rig_ErrorCode_ERR_BUSY;
  const uint32_t remaining = upload_.length - upload_.received;
  const uint32_t expected = remaining < kFlashPageSize ? remaining : uint32_t(kFlashPageSize);
  if (request.offset != upload_.received || request.data.size != expected) {
    upload_ = Upload{};
    return rig_ErrorCode_ERR_INVALID;
  }
  if (crc32(request.data.bytes, request.data.size) != request.crc32) {
    return reject_model(ModelCheck::kChunkCrc);
  }
  if (!store_.write_slot(upload_.slot, request.offset, request.data.bytes, request.data.size)) {
    upload_ = Upload{};
    return rig_ErrorCode_ERR_STORAGE;
  }
  // What the flash holds now, not what arrived, is what the board will run.
  if (crc32(store_.slot(upload_.slot) + request.offset, request.data.size) != request.crc32) {
    return reject_model(ModelCheck::kChunkCrc);
  }
  upload_.received += request.data.size;
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_model_commit() {
  if (!upload_.active || upload_.received != upload_.length) return reject_model(ModelCheck::kIncomplete);
  if (player_.active()) return rig_ErrorCode_ERR_BUSY;
  const uint8_t* image = store_.slot(upload_.slot);
  if (crc32(image, upload_.length) != upload_.crc32) return reject_model(ModelCheck::kCrc);
  ModelCheck check = ModelCheck::kOk;
  const Model candidate(ModelImage{image, upload_.length}, &check);
  if (check != ModelCheck::kOk) return reject_model(check);
  if (std::memcmp(candidate.id(), upload_.id, kModelIdSize) != 0) return reject_model(ModelCheck::kId);
  if (candidate.channel_count() != safety_.channel_count()) return reject_model(ModelCheck::kChannels);
  // A model trained beyond the board's limits was trained for another rig configuration.
  const ModelTables& t = candidate.tables();
  for (size_t k = 0; k < t.cluster_count; ++k) {
    for (uint8_t i = 0; i < t.channel_count; ++i) {
      if (t.upper[k * t.channel_count + i] > float(safety_.max_digits()[i])) {
        return reject_model(ModelCheck::kLimits);
      }
    }
  }
  if (upload_.persist && !store_.write_boot_record(upload_.slot, upload_.length, upload_.crc32)) {
    upload_ = Upload{};
    return rig_ErrorCode_ERR_STORAGE;
  }
  model_ = candidate;
  origin_ = upload_.persist ? ModelOrigin::kPersisted : ModelOrigin::kUploaded;
  model_slot_ = upload_.slot;
  upload_ = Upload{};
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_model_revert() {
  if (player_.active()) return rig_ErrorCode_ERR_BUSY;
  upload_ = Upload{};
  if (store_.boot_record().slot != kNoSlot && !store_.write_boot_record(kNoSlot, 0, 0)) {
    return rig_ErrorCode_ERR_STORAGE;
  }
  model_ = Model(compiled_in_);
  origin_ = model_.loaded() ? ModelOrigin::kCompiledIn : ModelOrigin::kNone;
  model_slot_ = kNoSlot;
  return rig_ErrorCode_OK;
}

void Board::on_vent() {
  if (player_.active()) finish_playback(PlaybackState::kIdle);
  safety_.vent();
}

void Board::latch_estop(uint32_t now) {
  if (!safety_.faulted()) {  // a fault already latched (every output at 0) keeps its first cause
    safety_.raise_fault(Fault::kEstop);  // latch and vent
    rig_Telemetry telemetry = rig_Telemetry_init_zero;
    telemetry.which_event = rig_Telemetry_fault_raised_tag;
    telemetry.event.fault_raised = rig_FaultCause_FAULT_ESTOP;
    send_telemetry(telemetry, now);
  }
  if (player_.active()) finish_playback(PlaybackState::kIdle);
}

void Board::command_point(uint32_t now) {
  const Point3 p = trajectory_.point(player_.index());
  rig_Telemetry telemetry = rig_Telemetry_init_zero;
  telemetry.which_event = rig_Telemetry_point_reached_tag;
  rig_PointReached& reached = telemetry.event.point_reached;
  if (trajectory_.kind() == TrajectoryKind::kDigits) {
    // The learned command as it is, no model: only the limits of now apply (clamped, flagged).
    uint8_t requested[kMaxChannels] = {};
    std::memcpy(requested, trajectory_.digits(player_.index()), trajectory_.channels());
    reached.clamped = safety_.apply(requested);
    reached.cluster = 0;
    reached.predicted_error_mm = std::numeric_limits<float>::quiet_NaN();  // no prediction
  } else {
    const float target[3] = {p.x, p.y, p.z};
    const InverseResult inverse = model_.inverse(target, safety_.max_digits());
    const bool limited = safety_.apply(inverse.digits);
    reached.cluster = inverse.cluster;
    reached.predicted_error_mm = inverse.predicted_error_mm;
    reached.clamped = inverse.clamped || limited;
  }
  reached.index = player_.index();
  reached.loop = player_.loop();
  reached.has_target = true;
  reached.target = to_vec3(p);
  reached.digits_count = safety_.channel_count();
  for (uint8_t c = 0; c < safety_.channel_count(); ++c) reached.digits[c] = safety_.outputs()[c];
  send_telemetry(telemetry, now);
}

void Board::finish_playback(PlaybackState state) {
  if (state == PlaybackState::kIdle) player_.stop();
  safety_.vent();
  // A lease held while a standalone playback ran was taken for that playback (a host that
  // raised the timeout, then went away while the board played on, cannot end it itself).
  if (player_.standalone()) safety_.end_lease(LeaseEnd::kPlaybackEnd);
  rig_Telemetry telemetry = rig_Telemetry_init_zero;
  telemetry.which_event = rig_Telemetry_playback_tag;
  telemetry.event.playback = static_cast<rig_PlaybackState>(player_.state());
  send_telemetry(telemetry, ports_.clock.millis());
}

void Board::fill_info(rig_Info* info) const {
  copy_string(info->firmware_version, sizeof info->firmware_version, kFirmwareVersion);
  info->protocol_version = kProtocolVersion;
  copy_string(info->board_id, sizeof info->board_id, config_.board_id);
  info->channel_count = safety_.channel_count();
  info->max_digit_count = safety_.channel_count();
  for (uint8_t c = 0; c < safety_.channel_count(); ++c) info->max_digit[c] = safety_.max_digits()[c];
  info->link_timeout_ms = safety_.link_timeout_ms();
  info->configured_link_timeout_ms = safety_.configured_link_timeout_ms();
  info->link_timeout_leased = safety_.leased();
  info->model_origin = static_cast<rig_ModelOrigin>(origin_);
  if (model_.loaded()) {
    const ModelTables& t = model_.tables();
    info->model_id.size = kModelIdSize;
    std::memcpy(info->model_id.bytes, model_.id(), kModelIdSize);
    info->model_clusters = model_.cluster_count();
    info->model_tree_nodes = model_.tree_node_count();
    info->model_refine_order = t.refine_order;
    info->model_candidates = (t.flags & kFlagSelectMin) ? t.cluster_count : t.candidates;
    info->model_refine_iterations = t.refine_iterations;
    info->model_quantize = model_.quantizes();
    info->model_select_min = (t.flags & kFlagSelectMin) != 0;
  }
  info->watchdog_reset = watchdog_reset_;
  info->waypoint_capacity = kMaxWaypoints;
  info->persistent_storage = store_.persistent();
  info->model_capacity = store_.present() ? kModelCapacity : 0;
  info->quantize_max_channels = kMaxQuantizeChannels;
  info->estop_input = ports_.estop.present();
  info->max_dwell_ms = kMaxDwellMs;
  info->max_loops = kMaxLoops;
  info->stored_capacity = store_.persistent() ? kMaxStoredPoints : 0;
  RecordSummary summary;
  if (store_.trajectory(&summary) != nullptr) {
    rig_StoredTrajectory& stored = info->boot_trajectory;
    info->has_boot_trajectory = true;
    stored.stored = true;
    stored.present = summary.options.boot;
    stored.kind = static_cast<rig_TrajectoryKind>(summary.kind);
    stored.shape = static_cast<rig_TrajectoryShape>(summary.shape);
    stored.point_count = summary.point_count;
    stored.dwell_ms = summary.settings.dwell_ms;
    stored.loops = summary.settings.loops;
    stored.rest_ms = summary.settings.rest_ms;
    copy_string(stored.name, sizeof stored.name, summary.options.name);
    if (summary.options.learned) {
      const Learning& l = summary.options.learning;
      stored.has_learned = true;
      const uint8_t none[kModelIdSize] = {};
      stored.learned.model_id.size = std::memcmp(l.model_id, none, kModelIdSize) == 0 ? 0 : kModelIdSize;
      std::memcpy(stored.learned.model_id.bytes, l.model_id, kModelIdSize);
      stored.learned.passes = l.passes;
      stored.learned.kept_pass = l.kept_pass;
      stored.learned.error_mean_mm = l.error_mean_mm;
      stored.learned.error_max_mm = l.error_max_mm;
    }
  }
}

void Board::fill_status(rig_Status* status, uint32_t now) const {
  status->digits_count = safety_.channel_count();
  for (uint8_t c = 0; c < safety_.channel_count(); ++c) status->digits[c] = safety_.outputs()[c];
  status->fault = static_cast<rig_FaultCause>(safety_.fault());
  status->playback = static_cast<rig_PlaybackState>(player_.state());
  status->point_index = player_.index();
  status->point_count = trajectory_.point_count();
  status->loop_index = player_.loop();
  status->uptime_ms = now;
  status->bad_frames = safety_.bad_frames_total();
  status->link_lost = safety_.link_lost();
  status->standalone = play_settings_.standalone && trajectory_.loaded();
  status->dropped_frames = dropped_tx_frames_;
  status->estop_input = estop_active_;
  status->link_timeout_ms = safety_.link_timeout_ms();
  status->configured_link_timeout_ms = safety_.configured_link_timeout_ms();
  status->link_timeout_leased = safety_.leased();
  status->lease_end = static_cast<rig_LeaseEnd>(safety_.lease_end());
  status->trajectory_kind = static_cast<rig_TrajectoryKind>(trajectory_.kind());
  status->resting = player_.resting();
  status->from_store = from_store_ && trajectory_.loaded();
}

void Board::fill_digits(rig_DigitsApplied* digits, bool clamped) const {
  digits->digits_count = safety_.channel_count();
  for (uint8_t c = 0; c < safety_.channel_count(); ++c) digits->digits[c] = safety_.outputs()[c];
  digits->clamped = clamped;
}

void Board::fill_upload(rig_ModelUpload* upload) const {
  upload->received = upload_.received;
  upload->length = upload_.length;
}

void Board::send_telemetry(rig_Telemetry& telemetry, uint32_t now) {
  telemetry.uptime_ms = now;
  rig_BoardMessage message = rig_BoardMessage_init_zero;
  message.which_kind = rig_BoardMessage_telemetry_tag;
  message.kind.telemetry = telemetry;
  send(message);
}

void Board::send_frame_error(rig_ErrorCode error, uint32_t seq) {
  rig_BoardMessage message = rig_BoardMessage_init_zero;
  message.which_kind = rig_BoardMessage_frame_error_tag;
  message.kind.frame_error.error = error;
  message.kind.frame_error.bad_frames = safety_.bad_frames_total();
  message.kind.frame_error.seq = seq;
  send(message);
}

void Board::send(const rig_BoardMessage& message) {
  const bool defer = dispatching_ && message.which_kind == rig_BoardMessage_telemetry_tag;
  // A frame that does not fit its queue is dropped whole: the host sees a missing message,
  // never a torn frame, and Status.dropped_frames counts it.
  if (!queue_frame(message, defer)) ++dropped_tx_frames_;
  if (!defer) flush_tx();
}

bool Board::queue_frame(const rig_BoardMessage& message, bool deferred) {
  pb_ostream_t stream = pb_ostream_from_buffer(payload_, sizeof payload_);
  if (!pb_encode(&stream, rig_BoardMessage_fields, &message)) return false;
  const size_t length = encode_frame(payload_, stream.bytes_written, wire_, sizeof wire_);
  if (length == 0) return false;
  if (!deferred) return tx_.push(wire_, length);
  // Deferred frames move to tx_ after the response: keep room there for the response too.
  if (tx_.free_space() < deferred_.size() + length + kMaxFrameOnWire) return false;
  return deferred_.push(wire_, length);
}

void Board::flush_tx() {
  while (!tx_.empty()) {
    const uint8_t* data = nullptr;
    const size_t run = tx_.contiguous(&data);
    const size_t written = ports_.link.write(data, run);
    tx_.discard(written);
    if (written < run) break;
  }
}

}  // namespace rig
