// The protocol layer's receiving half: frames, decoding, dispatch. Each request's wire form is
// checked as far as the wire alone decides (an enum in range, a value that fits a byte, a byte
// string of its fixed length) and converted to the rig layer's types; everything else the rig
// layer decides. The answers and telemetry: protocol_answers.cpp.
#include "rig/protocol.hpp"

#include <cstring>
#include <type_traits>

#include <pb_decode.h>

namespace rig {
namespace {

// The wire's enums against the core's mirrors: wire_enums.cpp. The wire's bounds (rig.options)
// against the core's, so a request converts without a check of its own:
static_assert(sizeof(rig_StoreTrajectory{}.name) == kStoredNameSize &&
                  sizeof(rig_StoredTrajectory{}.name) == kStoredNameSize,
              "stored names are kStoredNameSize bytes (rig.options)");
static_assert(sizeof(rig_Learning{}.model_id.bytes) == kModelIdSize &&
                  sizeof(rig_ModelBegin{}.model_id.bytes) == kModelIdSize &&
                  sizeof(rig_Info{}.model_id.bytes) == kModelIdSize,
              "a model id is kModelIdSize bytes (rig.options)");
template <typename Array>
constexpr size_t count_of = std::extent_v<Array>;
// One entry per channel in every digit list, up to kMaxChannels.
static_assert(count_of<decltype(rig_SetDigits::digits)> == kMaxChannels &&
                  count_of<decltype(rig_SetLimits::max_digit)> == kMaxChannels &&
                  count_of<decltype(rig_Info::max_digit)> == kMaxChannels &&
                  count_of<decltype(rig_DigitsApplied::digits)> == kMaxChannels &&
                  count_of<decltype(rig_TargetSolved::digits)> == kMaxChannels &&
                  count_of<decltype(rig_Status::digits)> == kMaxChannels &&
                  count_of<decltype(rig_PointReached::digits)> == kMaxChannels &&
                  sizeof(rig_DigitPoint::digits.bytes) == kMaxChannels,
              "every digit list holds kMaxChannels entries (rig.options)");
static_assert(sizeof(rig_ModelChunk{}.data.bytes) == kFlashPageSize,
              "a model chunk is one flash page (rig.options)");
static_assert(count_of<decltype(rig_LoadTrajectory::waypoints)> <= kMaxWaypoints &&
                  count_of<decltype(rig_LoadDigitPoints::points)> <= kMaxWaypoints,
              "a chunk of points fits a trajectory");
// Every request and every board message fits one frame's payload: nanopb's generated bounds
// (from rig.options) against the framing's buffers, so growing a message cannot overflow them.
static_assert(rig_Request_size <= kMaxPayload, "a Request no longer fits kMaxPayload");
static_assert(rig_BoardMessage_size <= kMaxPayload, "a BoardMessage no longer fits kMaxPayload");

rig_ErrorCode wire(Error error) { return static_cast<rig_ErrorCode>(error); }

Point3 to_point(const rig_Vec3& v) { return Point3{v.x, v.y, v.z}; }

rig_ErrorCode frame_error_code(FrameStatus status) {
  switch (status) {
    case FrameStatus::kCrcMismatch: return rig_ErrorCode_ERR_CRC;
    case FrameStatus::kOversize: return rig_ErrorCode_ERR_OVERSIZE;
    default: return rig_ErrorCode_ERR_DECODE;
  }
}

// The wire's digits are uint32: each must fit a byte.
bool to_digits(const uint32_t* values, pb_size_t count, uint8_t* out) {
  for (pb_size_t i = 0; i < count; ++i) {
    if (values[i] > 255) return false;
    out[i] = uint8_t(values[i]);
  }
  return true;
}

}  // namespace

Protocol::Protocol(Clock& clock, ByteStream& link, Rig& rig, const char* board_id)
    : clock_(clock), link_(link), rig_(rig), board_id_(board_id) {}

void Protocol::receive(uint32_t now) {
  read_link();
  for (int frames = 0; frames < kMaxFramesPerPoll && !rx_.empty();) {
    uint8_t byte = 0;
    rx_.pop(&byte);
    const FrameStatus status = assembler_.push(byte);
    if (status == FrameStatus::kNone) continue;
    handle_frame(status, now);
    ++frames;
  }
}

void Protocol::read_link() {
  uint8_t chunk[64];
  // Bounded: at most the ring's free space per pass, so a flooding host cannot starve the loop.
  while (rx_.free_space() > 0) {
    const size_t want = rx_.free_space() < sizeof chunk ? rx_.free_space() : sizeof chunk;
    const size_t got = link_.read(chunk, want);
    if (got == 0) break;
    rx_.push(chunk, got);
  }
}

void Protocol::handle_frame(FrameStatus status, uint32_t now) {
  uint32_t seq = 0;
  if (status == FrameStatus::kPayload) {
    request_ = rig_Request_init_zero;
    pb_istream_t stream = pb_istream_from_buffer(assembler_.payload(), assembler_.payload_length());
    if (pb_decode(&stream, rig_Request_fields, &request_)) {
      rig_.note_request(now);
      dispatch(now);
      return;
    }
    status = FrameStatus::kBadEncoding;
    seq = request_.seq;  // fields decode in order: seq (field 1) is usually read before the error
  }
  rig_.note_bad_frame(now, [&](uint32_t bad_frames) { send_frame_error(frame_error_code(status), seq, bad_frames); });
}

void Protocol::dispatch(uint32_t now) {
  dispatching_ = true;
  Outcome outcome;
  UploadResult upload;
  switch (request_.which_body) {
    case rig_Request_get_info_tag:
      outcome.body = rig_Response_info_tag;
      break;
    case rig_Request_set_digits_tag:
      outcome.error = set_digits(request_.body.set_digits, &outcome.clamped);
      outcome.body = rig_Response_digits_tag;
      break;
    case rig_Request_set_target_tag:
      outcome.error = set_target(request_.body.set_target, &outcome.target);
      outcome.body = rig_Response_target_tag;
      break;
    case rig_Request_vent_tag:
      rig_.vent();
      outcome.body = rig_Response_digits_tag;
      break;
    case rig_Request_clear_fault_tag:
      outcome.error = wire(rig_.clear_fault());
      outcome.body = rig_Response_status_tag;
      break;
    case rig_Request_set_limits_tag:
      outcome.error = set_limits(request_.body.set_limits);
      outcome.body = rig_Response_info_tag;
      break;
    case rig_Request_load_trajectory_tag:
      outcome.error = load_trajectory(request_.body.load_trajectory);
      outcome.body = rig_Response_status_tag;
      break;
    case rig_Request_load_digit_points_tag:
      outcome.error = load_digit_points(request_.body.load_digit_points);
      outcome.body = rig_Response_status_tag;
      break;
    case rig_Request_store_trajectory_tag:
      outcome.error = store_trajectory(request_.body.store_trajectory);
      outcome.body = rig_Response_info_tag;
      break;
    case rig_Request_play_stored_tag:
      outcome.error = wire(rig_.play_stored(now));
      outcome.body = rig_Response_status_tag;
      break;
    case rig_Request_clear_boot_trajectory_tag:
      outcome.error = wire(rig_.clear_stored_trajectory());
      outcome.body = rig_Response_status_tag;
      break;
    case rig_Request_play_tag:
      outcome.error = wire(rig_.play(now));
      outcome.body = rig_Response_status_tag;
      break;
    case rig_Request_pause_tag:
      rig_.pause(now);
      outcome.body = rig_Response_status_tag;
      break;
    case rig_Request_stop_tag:
      rig_.stop();
      outcome.body = rig_Response_status_tag;
      break;
    case rig_Request_get_status_tag:
      outcome.body = rig_Response_status_tag;
      break;
    case rig_Request_heartbeat_tag:
      break;
    case rig_Request_estop_tag:
      rig_.estop(now);
      outcome.body = rig_Response_status_tag;
      break;
    case rig_Request_model_begin_tag:
      upload = model_begin(request_.body.model_begin);
      outcome.body = rig_Response_upload_tag;
      break;
    case rig_Request_model_chunk_tag:
      upload = model_chunk(request_.body.model_chunk);
      outcome.body = rig_Response_upload_tag;
      break;
    case rig_Request_model_commit_tag:
      upload = rig_.model_commit();
      outcome.body = rig_Response_info_tag;
      break;
    case rig_Request_model_revert_tag:
      upload = rig_.model_revert();
      outcome.body = rig_Response_info_tag;
      break;
    default:
      outcome.error = rig_ErrorCode_ERR_UNSUPPORTED;
      break;
  }
  if (upload.error != Error::kOk) {
    outcome.error = wire(upload.error);
    outcome.check = upload.check;
  }
  respond(outcome);
  dispatching_ = false;
  uint8_t byte = 0;
  while (deferred_.pop(&byte)) tx_.push(&byte, 1);  // fits: tx_ was checked when deferring
  flush();
}

rig_ErrorCode Protocol::set_digits(const rig_SetDigits& request, bool* clamped) {
  uint8_t digits[kMaxChannels] = {};
  if (!to_digits(request.digits, request.digits_count, digits)) return rig_ErrorCode_ERR_INVALID;
  return wire(rig_.set_digits(digits, uint8_t(request.digits_count), clamped));
}

rig_ErrorCode Protocol::set_target(const rig_SetTarget& request, TargetSolution* solution) {
  return wire(rig_.set_target(Point3{request.x, request.y, request.z}, solution));
}

rig_ErrorCode Protocol::set_limits(const rig_SetLimits& request) {
  uint8_t max_digit[kMaxChannels] = {};
  if (!to_digits(request.max_digit, request.max_digit_count, max_digit)) return rig_ErrorCode_ERR_INVALID;
  LimitsChange change;
  change.max_digit = max_digit;
  change.max_digit_count = uint8_t(request.max_digit_count);
  change.link_timeout_ms = request.link_timeout_ms;
  change.lease_ms = request.link_timeout_lease_ms;
  change.end_lease = request.end_link_timeout_lease;
  return wire(rig_.set_limits(change));
}

rig_ErrorCode Protocol::load_trajectory(const rig_LoadTrajectory& request) {
  // nanopb stores whatever number 0..255 arrived (rig_TrajectoryShape is uint8_t in every build,
  // so any value is defined; 256 and above fail to decode).
  if (request.shape < rig_TrajectoryShape_TRAJECTORY_WAYPOINTS ||
      request.shape > rig_TrajectoryShape_TRAJECTORY_LEMNISCATE) {
    return rig_ErrorCode_ERR_INVALID;
  }
  LoadSettings settings;
  settings.dwell_ms = request.dwell_ms;
  settings.loops = request.loops;
  settings.rest_ms = request.rest_ms;
  settings.standalone = request.standalone;
  settings.start_at_boot = request.start_at_boot;
  if (request.shape == rig_TrajectoryShape_TRAJECTORY_WAYPOINTS) {
    Point3 points[count_of<decltype(rig_LoadTrajectory::waypoints)>];
    for (pb_size_t i = 0; i < request.waypoints_count; ++i) points[i] = to_point(request.waypoints[i]);
    return wire(rig_.load_waypoints(points, request.waypoints_count, request.append, settings));
  }
  ShapeParams params;
  params.shape = static_cast<Shape>(request.shape);
  params.start = to_point(request.start);
  params.direction = to_point(request.direction);
  params.centre = to_point(request.centre);
  params.radius = request.radius;
  params.rotation_x_deg = request.rotation_x_deg;
  params.spacing = request.spacing;
  return wire(rig_.load_shape(params, settings));
}

rig_ErrorCode Protocol::load_digit_points(const rig_LoadDigitPoints& request) {
  // Every point carries as many digits as the first; the rig checks that it is its channel count.
  const pb_size_t channels = request.points_count == 0 ? 0 : request.points[0].digits.size;
  constexpr size_t kChunk = count_of<decltype(rig_LoadDigitPoints::points)>;
  Point3 targets[kChunk];
  uint8_t digits[kChunk * kMaxChannels];
  for (pb_size_t i = 0; i < request.points_count; ++i) {
    if (request.points[i].digits.size != channels) return rig_ErrorCode_ERR_INVALID;
    targets[i] = to_point(request.points[i].target);  // absent: (0, 0, 0), protobuf's default
    std::memcpy(digits + i * channels, request.points[i].digits.bytes, channels);
  }
  LoadSettings settings;
  settings.dwell_ms = request.dwell_ms;
  settings.loops = request.loops;
  settings.rest_ms = request.rest_ms;
  settings.standalone = request.standalone;
  return wire(rig_.load_digit_points(targets, digits, request.points_count, uint8_t(channels), request.append,
                                     settings));
}

rig_ErrorCode Protocol::store_trajectory(const rig_StoreTrajectory& request) {
  StoreRequest store;
  store.replace = request.replace;
  store.options.boot = request.boot;
  std::memcpy(store.options.name, request.name, kStoredNameSize);
  if (request.has_learned) {
    const rig_Learning& l = request.learned;
    if (l.model_id.size != 0 && l.model_id.size != kModelIdSize) return rig_ErrorCode_ERR_INVALID;
    store.options.learned = true;
    std::memcpy(store.options.learning.model_id, l.model_id.bytes, l.model_id.size);  // empty: zeros
    store.options.learning.passes = l.passes;
    store.options.learning.kept_pass = l.kept_pass;
    store.options.learning.error_mean_mm = l.error_mean_mm;
    store.options.learning.error_max_mm = l.error_max_mm;
  }
  return wire(rig_.store_trajectory(store));
}

UploadResult Protocol::model_begin(const rig_ModelBegin& request) {
  if (request.model_id.size != kModelIdSize) return UploadResult{Error::kInvalid};
  UploadBegin begin;
  begin.length = request.length;
  begin.crc32 = request.crc32;
  std::memcpy(begin.model_id, request.model_id.bytes, kModelIdSize);
  begin.persist = request.persist;
  return rig_.model_begin(begin);
}

UploadResult Protocol::model_chunk(const rig_ModelChunk& request) {
  UploadChunk chunk;
  chunk.offset = request.offset;
  chunk.data = request.data.bytes;
  chunk.size = request.data.size;
  chunk.crc32 = request.crc32;
  return rig_.model_chunk(chunk);
}

}  // namespace rig
