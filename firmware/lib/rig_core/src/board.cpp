#include "rig/board.hpp"

#include <cmath>
#include <cstring>
#include <type_traits>

#include <pb_decode.h>
#include <pb_encode.h>

#include "rig/trajectory_blob.hpp"

namespace rig {
namespace {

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

Board::Board(const Ports& ports, const Model& model, const BoardConfig& config)
    : ports_(ports),
      model_(model),
      config_(config),
      dac_(ports.dac, config.dac),
      safety_(dac_, config.dac.channel_count) {}

void Board::begin() {
  const uint32_t now = ports_.clock.millis();
  safety_.begin(now);  // outputs to zero before anything else
  watchdog_reset_ = ports_.watchdog.caused_last_reset();
  if (watchdog_reset_) safety_.raise_fault(Fault::kWatchdog);
  start_boot_trajectory(now);
  ports_.watchdog.kick();
}

void Board::start_boot_trajectory(uint32_t now) {
  const size_t length = ports_.store.load(blob_, sizeof blob_);
  if (length == 0) return;
  store_has_blob_ = true;
  PlaySettings settings;
  if (!decode_trajectory_blob(blob_, length, &trajectory_, &settings)) return;
  settings.standalone = true;  // a boot trajectory runs with no host attached
  play_settings_ = settings;
  if (safety_.faulted() || !model_usable()) return;  // loaded, but waits for Play
  if (player_.play(now, trajectory_.point_count(), play_settings_) == PlaybackEvent::kCommandPoint) {
    command_point(now);
  }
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
  if (safety_.check_link(now, player_.active() && player_.standalone())) {
    if (player_.active()) finish_playback(PlaybackState::kIdle);
    rig_Telemetry telemetry = rig_Telemetry_init_zero;
    telemetry.which_event = rig_Telemetry_link_lost_tag;
    telemetry.event.link_lost = true;
    send_telemetry(telemetry, now);
  }
  switch (player_.step(now)) {
    case PlaybackEvent::kCommandPoint: command_point(now); break;
    case PlaybackEvent::kFinished: finish_playback(PlaybackState::kDone); break;
    case PlaybackEvent::kNone: break;
  }
  flush_tx();
  ports_.watchdog.kick();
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
    if (player_.active()) finish_playback(PlaybackState::kIdle);
    rig_Telemetry telemetry = rig_Telemetry_init_zero;
    telemetry.which_event = rig_Telemetry_fault_raised_tag;
    telemetry.event.fault_raised = rig_FaultCause_FAULT_BAD_FRAMES;
    send_telemetry(telemetry, now);
  }
}

void Board::dispatch(uint32_t now) {
  dispatching_ = true;
  message_ = rig_BoardMessage_init_zero;
  message_.which_kind = rig_BoardMessage_response_tag;
  rig_Response& response = message_.kind.response;
  response.seq = request_.seq;
  rig_ErrorCode error = rig_ErrorCode_OK;
  switch (request_.which_body) {
    case rig_Request_get_info_tag:
      response.which_body = rig_Response_info_tag;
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
      safety_.clear_fault();
      safety_.clear_link_lost();
      response.which_body = rig_Response_status_tag;
      break;
    case rig_Request_set_limits_tag:
      error = on_set_limits(request_.body.set_limits);
      if (error == rig_ErrorCode_OK) response.which_body = rig_Response_info_tag;
      break;
    case rig_Request_load_trajectory_tag:
      error = on_load_trajectory(request_.body.load_trajectory);
      if (error == rig_ErrorCode_OK) response.which_body = rig_Response_status_tag;
      break;
    case rig_Request_play_tag:
      error = on_play(now);
      if (error == rig_ErrorCode_OK) response.which_body = rig_Response_status_tag;
      break;
    case rig_Request_pause_tag:
      if (player_.state() == PlaybackState::kPlaying) {
        player_.pause(now);
        rig_Telemetry telemetry = rig_Telemetry_init_zero;
        telemetry.which_event = rig_Telemetry_playback_tag;
        telemetry.event.playback = rig_PlaybackState_PLAYBACK_PAUSED;
        send_telemetry(telemetry, now);
      }
      response.which_body = rig_Response_status_tag;
      break;
    case rig_Request_stop_tag:
      on_vent();
      player_.reset();
      response.which_body = rig_Response_status_tag;
      break;
    case rig_Request_get_status_tag:
      response.which_body = rig_Response_status_tag;
      break;
    case rig_Request_heartbeat_tag:
      break;
    case rig_Request_estop_tag:
      on_estop(now);
      response.which_body = rig_Response_status_tag;
      break;
    default:
      error = rig_ErrorCode_ERR_UNSUPPORTED;
      break;
  }
  respond(error);
  dispatching_ = false;
  uint8_t byte = 0;
  while (deferred_.pop(&byte)) tx_.push(&byte, 1);  // fits: tx_ was checked when deferring
  flush_tx();
}

void Board::respond(rig_ErrorCode error) {
  // Digits and target bodies were filled by their handlers; info and status are filled here
  // from the board state as it is after the request.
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
  }
  send(message_);
}

bool Board::model_usable() const {
  return model_.loaded() && model_.channel_count() == safety_.channel_count();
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
  message_ = rig_BoardMessage_init_zero;
  message_.kind.response.which_body = rig_Response_digits_tag;
  fill_digits(&message_.kind.response.body.digits, clamped);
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
  const InverseResult inverse = model_.inverse(target);
  const bool limited = safety_.apply(inverse.digits);
  safety_.clear_link_lost();
  if (player_.state() == PlaybackState::kDone) player_.reset();
  message_ = rig_BoardMessage_init_zero;
  rig_Response& response = message_.kind.response;
  response.which_body = rig_Response_target_tag;
  response.body.target.cluster = inverse.cluster;
  response.body.target.digits_count = safety_.channel_count();
  for (uint8_t c = 0; c < safety_.channel_count(); ++c) {
    response.body.target.digits[c] = safety_.outputs()[c];
  }
  response.body.target.clamped = inverse.clamped || limited;
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_set_limits(const rig_SetLimits& request) {
  if (request.max_digit_count > safety_.channel_count()) return rig_ErrorCode_ERR_INVALID;
  for (pb_size_t i = 0; i < request.max_digit_count; ++i) {
    if (request.max_digit[i] > 255) return rig_ErrorCode_ERR_INVALID;
  }
  if (request.link_timeout_ms != 0 && (request.link_timeout_ms < kMinLinkTimeoutMs ||
                                       request.link_timeout_ms > kMaxLinkTimeoutMs)) {
    return rig_ErrorCode_ERR_INVALID;
  }
  for (pb_size_t i = 0; i < request.max_digit_count; ++i) {
    safety_.set_max_digit(uint8_t(i), uint8_t(request.max_digit[i]));
  }
  if (request.link_timeout_ms != 0) safety_.set_link_timeout_ms(request.link_timeout_ms);
  return rig_ErrorCode_OK;
}

rig_ErrorCode Board::on_load_trajectory(const rig_LoadTrajectory& request) {
  // nanopb stores whatever number arrived in the enum field; reading an out-of-range value as the
  // enum type is undefined behaviour, so the range check reads its bytes as a plain integer.
  // (Its size follows the ABI: 4 bytes natively, 1 byte with the ARM EABI's short enums.)
  std::underlying_type_t<rig_TrajectoryShape> shape_number;
  std::memcpy(&shape_number, &request.shape, sizeof shape_number);
  if (int32_t(shape_number) < rig_TrajectoryShape_TRAJECTORY_WAYPOINTS ||
      int32_t(shape_number) > rig_TrajectoryShape_TRAJECTORY_LEMNISCATE) {
    return rig_ErrorCode_ERR_INVALID;
  }
  if (player_.active()) return rig_ErrorCode_ERR_BUSY;
  TrajectoryError error;
  if (request.shape == rig_TrajectoryShape_TRAJECTORY_WAYPOINTS) {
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
  play_settings_.dwell_ms = request.dwell_ms == 0 ? kDefaultDwellMs : request.dwell_ms;
  play_settings_.loops = request.loops == 0 ? 1 : request.loops;
  play_settings_.standalone = request.standalone || request.start_at_boot;
  player_.reset();
  save_boot_trajectory(request.start_at_boot);
  return rig_ErrorCode_OK;
}

void Board::save_boot_trajectory(bool start_at_boot) {
  if (start_at_boot) {
    const size_t length = encode_trajectory_blob(trajectory_, play_settings_, blob_, sizeof blob_);
    if (length != 0 && ports_.store.save(blob_, length)) store_has_blob_ = true;
  } else if (store_has_blob_) {
    // A trajectory loaded without start_at_boot replaces the boot trajectory by none.
    if (ports_.store.save(blob_, 0)) store_has_blob_ = false;
  }
}

rig_ErrorCode Board::on_play(uint32_t now) {
  if (safety_.faulted()) return rig_ErrorCode_ERR_FAULT;
  if (!trajectory_.loaded()) return rig_ErrorCode_ERR_NO_TRAJECTORY;
  if (!model_usable()) return rig_ErrorCode_ERR_NO_MODEL;
  if (player_.state() == PlaybackState::kPlaying) return rig_ErrorCode_OK;
  if (player_.state() == PlaybackState::kDone) player_.reset();
  safety_.clear_link_lost();
  const PlaybackEvent event = player_.play(now, trajectory_.point_count(), play_settings_);
  rig_Telemetry telemetry = rig_Telemetry_init_zero;
  telemetry.which_event = rig_Telemetry_playback_tag;
  telemetry.event.playback = rig_PlaybackState_PLAYBACK_PLAYING;
  send_telemetry(telemetry, now);
  if (event == PlaybackEvent::kCommandPoint) command_point(now);
  return rig_ErrorCode_OK;
}

void Board::on_vent() {
  if (player_.active()) finish_playback(PlaybackState::kIdle);
  safety_.vent();
}

void Board::on_estop(uint32_t now) {
  if (player_.active()) finish_playback(PlaybackState::kIdle);
  if (safety_.faulted()) return;  // already latched with every output at 0: keep the first cause
  safety_.raise_fault(Fault::kEstop);  // latch and vent
  rig_Telemetry telemetry = rig_Telemetry_init_zero;
  telemetry.which_event = rig_Telemetry_fault_raised_tag;
  telemetry.event.fault_raised = rig_FaultCause_FAULT_ESTOP;
  send_telemetry(telemetry, now);
}

void Board::command_point(uint32_t now) {
  const Point3 p = trajectory_.point(player_.index());
  const float target[3] = {p.x, p.y, p.z};
  const InverseResult inverse = model_.inverse(target);
  safety_.apply(inverse.digits);
  rig_Telemetry telemetry = rig_Telemetry_init_zero;
  telemetry.which_event = rig_Telemetry_point_reached_tag;
  rig_PointReached& reached = telemetry.event.point_reached;
  reached.index = player_.index();
  reached.loop = player_.loop();
  reached.has_target = true;
  reached.target = to_vec3(p);
  reached.cluster = inverse.cluster;
  reached.digits_count = safety_.channel_count();
  for (uint8_t c = 0; c < safety_.channel_count(); ++c) reached.digits[c] = safety_.outputs()[c];
  send_telemetry(telemetry, now);
}

void Board::finish_playback(PlaybackState state) {
  if (state == PlaybackState::kIdle) player_.stop();
  safety_.vent();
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
  if (model_.loaded()) {
    info->model_id.size = kModelIdSize;
    std::memcpy(info->model_id.bytes, model_.id(), kModelIdSize);
    info->model_clusters = model_.cluster_count();
    info->model_tree_nodes = model_.tree_node_count();
  }
  info->watchdog_reset = watchdog_reset_;
  info->waypoint_capacity = kMaxWaypoints;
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
}

void Board::fill_digits(rig_DigitsApplied* digits, bool clamped) const {
  digits->digits_count = safety_.channel_count();
  for (uint8_t c = 0; c < safety_.channel_count(); ++c) digits->digits[c] = safety_.outputs()[c];
  digits->clamped = clamped;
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
  // never a torn frame.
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
