// The protocol layer's sending half: the one place a board message is built. A request's answer
// (Response: its error, and its body from the rig's state as it is after the request), the
// telemetry of every RigEvents event, FrameError; then nanopb encoding and framing into the
// transmit queue.
#include <cstring>

#include <pb_encode.h>

#include "rig/protocol.hpp"

namespace rig {
namespace {

void copy_string(char* out, size_t capacity, const char* text) {
  size_t i = 0;
  for (; text != nullptr && text[i] != '\0' && i + 1 < capacity; ++i) out[i] = text[i];
  out[i] = '\0';
}

rig_Vec3 to_vec3(const Point3& p) { return rig_Vec3{p.x, p.y, p.z}; }

// The outputs, one per channel: every digits field of the wire.
pb_size_t fill_outputs(const SafetySupervisor& safety, uint32_t* digits) {
  for (uint8_t c = 0; c < safety.channel_count(); ++c) digits[c] = safety.outputs()[c];
  return safety.channel_count();
}

}  // namespace

void Protocol::respond(const Outcome& outcome) {
  // On an error the body is empty; else it is filled from the rig's state after the request.
  const uint32_t now = clock_.millis();
  message_ = rig_BoardMessage_init_zero;
  message_.which_kind = rig_BoardMessage_response_tag;
  rig_Response& response = message_.kind.response;
  response.seq = request_.seq;
  response.error = outcome.error;
  if (outcome.error == rig_ErrorCode_ERR_MODEL_REJECTED) {
    response.model_check = static_cast<rig_ModelCheck>(outcome.check);
  }
  if (outcome.error == rig_ErrorCode_OK) {
    response.which_body = outcome.body;
    switch (outcome.body) {
      case rig_Response_info_tag: fill_info(&response.body.info); break;
      case rig_Response_status_tag: fill_status(&response.body.status, now); break;
      case rig_Response_upload_tag: fill_upload(&response.body.upload); break;
      case rig_Response_digits_tag: fill_digits(&response.body.digits, outcome.clamped); break;
      case rig_Response_target_tag: fill_target(&response.body.target, outcome.target); break;
      default: break;
    }
  }
  send(message_);
}

void Protocol::fill_info(rig_Info* info) const {
  const SafetySupervisor& safety = rig_.safety();
  const Model& model = rig_.model();
  const Store& store = rig_.store();
  copy_string(info->firmware_version, sizeof info->firmware_version, kFirmwareVersion);
  info->protocol_version = kProtocolVersion;
  copy_string(info->board_id, sizeof info->board_id, board_id_);
  info->channel_count = safety.channel_count();
  info->max_digit_count = safety.channel_count();
  for (uint8_t c = 0; c < safety.channel_count(); ++c) info->max_digit[c] = safety.max_digits()[c];
  info->link_timeout_ms = safety.link_timeout_ms();
  info->configured_link_timeout_ms = safety.configured_link_timeout_ms();
  info->link_timeout_leased = safety.leased();
  info->model_origin = static_cast<rig_ModelOrigin>(rig_.model_origin());
  if (model.loaded()) {
    const ModelTables& t = model.tables();
    info->model_id.size = kModelIdSize;
    std::memcpy(info->model_id.bytes, model.id(), kModelIdSize);
    info->model_clusters = model.cluster_count();
    info->model_tree_nodes = model.tree_node_count();
    info->model_refine_order = t.refine_order;
    info->model_candidates = (t.flags & kFlagSelectMin) ? t.cluster_count : t.candidates;
    info->model_refine_iterations = t.refine_iterations;
    info->model_quantize = model.quantizes();
    info->model_select_min = (t.flags & kFlagSelectMin) != 0;
  }
  info->watchdog_reset = rig_.watchdog_reset();
  info->waypoint_capacity = kMaxWaypoints;
  info->persistent_storage = store.persistent();
  info->model_capacity = store.present() ? kModelCapacity : 0;
  info->quantize_max_channels = kMaxQuantizeChannels;
  info->estop_input = rig_.estop_input_present();
  info->max_dwell_ms = kMaxDwellMs;
  info->max_loops = kMaxLoops;
  info->stored_capacity = store.persistent() ? kMaxStoredPoints : 0;
  RecordSummary summary;
  if (store.trajectory(&summary) != nullptr) {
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

void Protocol::fill_status(rig_Status* status, uint32_t now) const {
  const SafetySupervisor& safety = rig_.safety();
  const Player& player = rig_.player();
  const Trajectory& trajectory = rig_.trajectory();
  status->digits_count = fill_outputs(safety, status->digits);
  status->fault = static_cast<rig_FaultCause>(safety.fault());
  status->playback = static_cast<rig_PlaybackState>(player.state());
  status->point_index = player.index();
  status->point_count = trajectory.point_count();
  status->loop_index = player.loop();
  status->uptime_ms = now;
  status->bad_frames = safety.bad_frames_total();
  status->link_lost = safety.link_lost();
  status->standalone = rig_.play_settings().standalone && trajectory.loaded();
  status->dropped_frames = dropped_frames_;
  status->estop_input = rig_.estop_input_active();
  status->link_timeout_ms = safety.link_timeout_ms();
  status->configured_link_timeout_ms = safety.configured_link_timeout_ms();
  status->link_timeout_leased = safety.leased();
  status->lease_end = static_cast<rig_LeaseEnd>(safety.lease_end());
  status->trajectory_kind = static_cast<rig_TrajectoryKind>(trajectory.kind());
  status->resting = player.resting();
  status->from_store = rig_.from_store();
}

void Protocol::fill_digits(rig_DigitsApplied* digits, bool clamped) const {
  digits->digits_count = fill_outputs(rig_.safety(), digits->digits);
  digits->clamped = clamped;
}

void Protocol::fill_target(rig_TargetSolved* target, const TargetSolution& solution) const {
  target->cluster = solution.cluster;
  target->digits_count = fill_outputs(rig_.safety(), target->digits);
  target->clamped = solution.clamped;
  target->predicted_error_mm = solution.predicted_error_mm;
}

void Protocol::fill_upload(rig_ModelUpload* upload) const {
  upload->received = rig_.uploader().received();
  upload->length = rig_.uploader().length();
}

void Protocol::fault_raised(Fault cause, uint32_t now) {
  rig_Telemetry telemetry = rig_Telemetry_init_zero;
  telemetry.which_event = rig_Telemetry_fault_raised_tag;
  telemetry.event.fault_raised = static_cast<rig_FaultCause>(cause);
  send_telemetry(telemetry, now);
}

void Protocol::link_lost(uint32_t now) {
  rig_Telemetry telemetry = rig_Telemetry_init_zero;
  telemetry.which_event = rig_Telemetry_link_lost_tag;
  telemetry.event.link_lost = true;
  send_telemetry(telemetry, now);
}

void Protocol::playback_changed(PlaybackState state, uint32_t now) {
  rig_Telemetry telemetry = rig_Telemetry_init_zero;
  telemetry.which_event = rig_Telemetry_playback_tag;
  telemetry.event.playback = static_cast<rig_PlaybackState>(state);
  send_telemetry(telemetry, now);
}

void Protocol::point_commanded(const PointCommand& point, uint32_t now) {
  rig_Telemetry telemetry = rig_Telemetry_init_zero;
  telemetry.which_event = rig_Telemetry_point_reached_tag;
  rig_PointReached& reached = telemetry.event.point_reached;
  reached.index = point.index;
  reached.loop = point.loop;
  reached.has_target = true;
  reached.target = to_vec3(point.target);
  reached.cluster = point.cluster;
  reached.digits_count = fill_outputs(rig_.safety(), reached.digits);
  reached.predicted_error_mm = point.predicted_error_mm;
  reached.clamped = point.clamped;
  send_telemetry(telemetry, now);
}

void Protocol::send_telemetry(rig_Telemetry& telemetry, uint32_t now) {
  telemetry.uptime_ms = now;
  rig_BoardMessage message = rig_BoardMessage_init_zero;
  message.which_kind = rig_BoardMessage_telemetry_tag;
  message.kind.telemetry = telemetry;
  send(message);
}

void Protocol::send_frame_error(rig_ErrorCode error, uint32_t seq, uint32_t bad_frames) {
  rig_BoardMessage message = rig_BoardMessage_init_zero;
  message.which_kind = rig_BoardMessage_frame_error_tag;
  message.kind.frame_error.error = error;
  message.kind.frame_error.bad_frames = bad_frames;
  message.kind.frame_error.seq = seq;
  send(message);
}

void Protocol::send(const rig_BoardMessage& message) {
  const bool defer = dispatching_ && message.which_kind == rig_BoardMessage_telemetry_tag;
  // A frame that does not fit its queue is dropped whole: the host sees a missing message,
  // never a torn frame, and Status.dropped_frames counts it.
  if (!queue_frame(message, defer)) ++dropped_frames_;
  if (!defer) flush();
}

bool Protocol::queue_frame(const rig_BoardMessage& message, bool deferred) {
  pb_ostream_t stream = pb_ostream_from_buffer(payload_, sizeof payload_);
  if (!pb_encode(&stream, rig_BoardMessage_fields, &message)) return false;
  const size_t length = encode_frame(payload_, stream.bytes_written, wire_, sizeof wire_);
  if (length == 0) return false;
  if (!deferred) return tx_.push(wire_, length);
  // Deferred frames move to tx_ after the response: keep room there for the response too.
  if (tx_.free_space() < deferred_.size() + length + kMaxFrameOnWire) return false;
  return deferred_.push(wire_, length);
}

void Protocol::flush() {
  while (!tx_.empty()) {
    const uint8_t* data = nullptr;
    const size_t run = tx_.contiguous(&data);
    const size_t written = link_.write(data, run);
    tx_.discard(written);
    if (written < run) break;
  }
}

}  // namespace rig
