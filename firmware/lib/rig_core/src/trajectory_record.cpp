#include "rig/trajectory_record.hpp"

#include <cmath>
#include <cstring>

#include "rig/crc32.hpp"

namespace rig {
namespace {

constexpr uint8_t kMagic[4] = {'R', 'G', 'T', 'R'};
constexpr uint8_t kFormatVersion = 1;
constexpr uint8_t kContentCleared = 0;
constexpr uint8_t kContentTrajectory = 1;
constexpr uint8_t kFlagBoot = 0x01;
constexpr size_t kHeaderCrcAt = kFlashPageSize - 4;
constexpr size_t kDataCapacity = (kTrajectoryRecordPages - 1) * kFlashPageSize;
static_assert(kMaxStoredPoints * kStoredPointMaxBytes <= kDataCapacity, "the points fit the record");
static_assert(kMaxStoredPoints <= 0xFFFF, "the point count is a u16");

// Header offsets.
constexpr size_t kAtSequence = 4, kAtVersion = 8, kAtContent = 9, kAtKind = 10, kAtFlags = 11,
                 kAtShape = 12, kAtChannels = 13, kAtPoints = 14, kAtDataLength = 16,
                 kAtDataCrc = 20, kAtDwell = 24, kAtLoops = 28, kAtRest = 32, kAtParams = 36,
                 kAtName = 84, kAtLearned = 100, kAtModelId = 104, kAtPasses = 120,
                 kAtKeptPass = 124, kAtErrorMean = 128, kAtErrorMax = 132, kAtZeros = 136;
static_assert(kAtParams + 12 * 4 == kAtName && kAtName + kStoredNameSize == kAtLearned &&
                  kAtModelId + kModelIdSize == kAtPasses,
              "header fields are contiguous");

void put_u16(uint8_t* p, uint16_t v) { p[0] = uint8_t(v); p[1] = uint8_t(v >> 8); }
void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = uint8_t(v >> (8 * i));
}
void put_f32(uint8_t* p, float v) { uint32_t bits; std::memcpy(&bits, &v, 4); put_u32(p, bits); }
uint16_t get_u16(const uint8_t* p) { return uint16_t(p[0] | (uint16_t(p[1]) << 8)); }
uint32_t get_u32(const uint8_t* p) {
  return uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | (uint32_t(p[3]) << 24);
}
float get_f32(const uint8_t* p) { const uint32_t bits = get_u32(p); float v; std::memcpy(&v, &bits, 4); return v; }
Point3 get_point(const uint8_t* p) { return Point3{get_f32(p), get_f32(p + 4), get_f32(p + 8)}; }

size_t point_stride(const Trajectory& t) { return 12 + t.channels(); }
size_t data_points(const Trajectory& t) {
  const bool listed = t.kind() == TrajectoryKind::kDigits || t.params().shape == Shape::kWaypoints;
  return listed ? t.point_count() : 0;
}

// The byte at `at` of point k's stored form: target x, y, z (f32), then its digits.
uint8_t point_byte(const Trajectory& t, uint32_t k, size_t at) {
  if (at >= 12) return t.digits(k)[at - 12];
  const Point3 p = t.point(k);
  const float v = at < 4 ? p.x : at < 8 ? p.y : p.z;
  uint8_t bytes[4];
  put_f32(bytes, v);
  return bytes[at % 4];
}

void put_params(uint8_t* p, const ShapeParams& s) {
  const float values[12] = {s.start.x,  s.start.y,  s.start.z, s.direction.x, s.direction.y,
                            s.direction.z, s.centre.x, s.centre.y, s.centre.z, s.radius,
                            s.rotation_x_deg, s.spacing};
  for (int i = 0; i < 12; ++i) put_f32(p + 4 * i, values[i]);
}
ShapeParams get_params(const uint8_t* p, Shape shape) {
  ShapeParams s;
  s.shape = shape;
  s.start = get_point(p);
  s.direction = get_point(p + 12);
  s.centre = get_point(p + 24);
  s.radius = get_f32(p + 36);
  s.rotation_x_deg = get_f32(p + 40);
  s.spacing = get_f32(p + 44);
  return s;
}

bool all_zero(const uint8_t* p, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    if (p[i] != 0) return false;
  }
  return true;
}

}  // namespace

bool valid_stored_name(const char* name, size_t capacity) {
  for (size_t i = 0; i < capacity && i < kStoredNameSize; ++i) {
    if (name[i] == '\0') return true;
    if (name[i] < 0x20 || name[i] > 0x7E) return false;
  }
  return false;  // no terminating NUL within kStoredNameSize bytes
}

size_t record_data_length(const Trajectory& trajectory) {
  return data_points(trajectory) * point_stride(trajectory);
}

void record_data(const Trajectory& trajectory, size_t offset, uint8_t* out, size_t length) {
  const size_t stride = point_stride(trajectory);
  for (size_t i = 0; i < length; ++i) {
    const size_t at = offset + i;
    out[i] = point_byte(trajectory, static_cast<uint32_t>(at / stride), at % stride);
  }
}

void encode_record_header(const Trajectory& trajectory, const PlaySettings& settings,
                          const StoreOptions& options, uint32_t sequence, uint32_t data_crc,
                          uint8_t out[kFlashPageSize]) {
  std::memset(out, 0, kFlashPageSize);
  std::memcpy(out, kMagic, 4);
  put_u32(out + kAtSequence, sequence);
  out[kAtVersion] = kFormatVersion;
  out[kAtContent] = kContentTrajectory;
  out[kAtKind] = static_cast<uint8_t>(trajectory.kind());
  out[kAtFlags] = options.boot ? kFlagBoot : 0;
  out[kAtShape] = static_cast<uint8_t>(trajectory.params().shape);
  out[kAtChannels] = trajectory.channels();
  put_u16(out + kAtPoints, static_cast<uint16_t>(data_points(trajectory)));
  put_u32(out + kAtDataLength, static_cast<uint32_t>(record_data_length(trajectory)));
  put_u32(out + kAtDataCrc, data_crc);
  put_u32(out + kAtDwell, settings.dwell_ms);
  put_u32(out + kAtLoops, settings.loops);
  put_u32(out + kAtRest, settings.rest_ms);
  put_params(out + kAtParams, trajectory.params());
  for (size_t i = 0; i + 1 < kStoredNameSize && options.name[i] != '\0'; ++i) out[kAtName + i] = uint8_t(options.name[i]);
  if (options.learned) {
    out[kAtLearned] = 1;
    std::memcpy(out + kAtModelId, options.learning.model_id, kModelIdSize);
    put_u32(out + kAtPasses, options.learning.passes);
    put_u32(out + kAtKeptPass, options.learning.kept_pass);
    put_f32(out + kAtErrorMean, options.learning.error_mean_mm);
    put_f32(out + kAtErrorMax, options.learning.error_max_mm);
  }
  put_u32(out + kHeaderCrcAt, crc32(out, kHeaderCrcAt));
}

void encode_cleared_header(uint32_t sequence, uint8_t out[kFlashPageSize]) {
  std::memset(out, 0, kFlashPageSize);
  std::memcpy(out, kMagic, 4);
  put_u32(out + kAtSequence, sequence);
  out[kAtVersion] = kFormatVersion;
  out[kAtContent] = kContentCleared;
  put_u32(out + kHeaderCrcAt, crc32(out, kHeaderCrcAt));
}

RecordState read_record(const uint8_t* pages, uint32_t* sequence, RecordSummary* summary) {
  const uint8_t* h = pages;
  if (std::memcmp(h, kMagic, 4) != 0 || h[kAtVersion] != kFormatVersion ||
      get_u32(h + kHeaderCrcAt) != crc32(h, kHeaderCrcAt)) {
    return RecordState::kInvalid;
  }
  *sequence = get_u32(h + kAtSequence);
  if (h[kAtContent] == kContentCleared) return RecordState::kCleared;
  if (h[kAtContent] != kContentTrajectory) return RecordState::kInvalid;

  // Every field within what this firmware writes and accepts: a record from another firmware
  // (or a corrupted one that kept its CRCs) is never played.
  const uint8_t kind = h[kAtKind];
  const uint8_t shape = h[kAtShape];
  const uint8_t channels = h[kAtChannels];
  const uint16_t points = get_u16(h + kAtPoints);
  const uint32_t data_length = get_u32(h + kAtDataLength);
  if (kind > static_cast<uint8_t>(TrajectoryKind::kDigits) || (h[kAtFlags] & ~kFlagBoot) != 0 ||
      shape > static_cast<uint8_t>(Shape::kLemniscate) || h[kAtLearned] > 1 ||
      !all_zero(h + kAtLearned + 1, 3) || !all_zero(h + kAtZeros, kHeaderCrcAt - kAtZeros)) {
    return RecordState::kInvalid;
  }
  const bool digits = kind == static_cast<uint8_t>(TrajectoryKind::kDigits);
  const bool listed = digits || shape == static_cast<uint8_t>(Shape::kWaypoints);
  if (digits ? (shape != 0 || channels == 0 || channels > kMaxChannels) : channels != 0) {
    return RecordState::kInvalid;
  }
  if (listed ? (points == 0 || points > kMaxStoredPoints) : points != 0) return RecordState::kInvalid;
  if (data_length != size_t(points) * (12 + channels)) return RecordState::kInvalid;
  const uint8_t* data = pages + kFlashPageSize;
  if (get_u32(h + kAtDataCrc) != crc32(data, data_length)) return RecordState::kInvalid;

  RecordSummary s;
  s.kind = static_cast<TrajectoryKind>(kind);
  s.shape = static_cast<Shape>(shape);
  s.channels = channels;
  s.settings.dwell_ms = get_u32(h + kAtDwell);
  s.settings.loops = get_u32(h + kAtLoops);
  s.settings.rest_ms = get_u32(h + kAtRest);
  s.settings.standalone = true;
  if (s.settings.dwell_ms == 0 || s.settings.dwell_ms > kMaxDwellMs || s.settings.loops == 0 ||
      s.settings.loops > kMaxLoops || s.settings.rest_ms > kMaxRestMs) {
    return RecordState::kInvalid;
  }
  const char* name = reinterpret_cast<const char*>(h + kAtName);
  if (!valid_stored_name(name, kStoredNameSize)) return RecordState::kInvalid;
  std::memcpy(s.options.name, name, kStoredNameSize);
  s.options.boot = (h[kAtFlags] & kFlagBoot) != 0;
  s.options.learned = h[kAtLearned] == 1;
  if (s.options.learned) {
    Learning& l = s.options.learning;
    std::memcpy(l.model_id, h + kAtModelId, kModelIdSize);
    l.passes = get_u32(h + kAtPasses);
    l.kept_pass = get_u32(h + kAtKeptPass);
    l.error_mean_mm = get_f32(h + kAtErrorMean);
    l.error_max_mm = get_f32(h + kAtErrorMax);
    if (l.kept_pass > l.passes || !std::isfinite(l.error_mean_mm) || !std::isfinite(l.error_max_mm)) {
      return RecordState::kInvalid;
    }
  } else if (!all_zero(h + kAtModelId, kAtZeros - kAtModelId)) {
    return RecordState::kInvalid;
  }
  if (listed) {
    const size_t stride = 12 + channels;
    for (uint16_t k = 0; k < points; ++k) {
      const Point3 p = get_point(data + k * stride);
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) return RecordState::kInvalid;
    }
    s.point_count = points;
  } else {
    TrajectoryError error = TrajectoryError::kOk;
    s.point_count = shape_point_count(get_params(h + kAtParams, s.shape), &error);
    if (error != TrajectoryError::kOk || s.point_count == 0) return RecordState::kInvalid;
  }
  *summary = s;
  return RecordState::kTrajectory;
}

bool load_record(const uint8_t* pages, Trajectory* trajectory, PlaySettings* settings) {
  uint32_t sequence = 0;
  RecordSummary summary;
  if (read_record(pages, &sequence, &summary) != RecordState::kTrajectory) return false;
  if (summary.kind == TrajectoryKind::kTargets && summary.shape != Shape::kWaypoints) {
    if (trajectory->set_shape(get_params(pages + kAtParams, summary.shape)) != TrajectoryError::kOk) return false;
  } else {
    // In chunks, so the stack holds 16 points, not a whole list; the record was checked above,
    // so no chunk can fail (and the first replaces whatever was loaded).
    constexpr uint32_t kChunk = 16;
    const uint8_t channels = summary.channels;
    const size_t stride = 12 + channels;
    const uint8_t* data = pages + kFlashPageSize;
    for (uint32_t first = 0; first < summary.point_count; first += kChunk) {
      const uint32_t n = summary.point_count - first < kChunk ? summary.point_count - first : kChunk;
      Point3 targets[kChunk];
      uint8_t digits[kChunk * kMaxChannels];
      for (uint32_t i = 0; i < n; ++i) {
        const uint8_t* point = data + (first + i) * stride;
        targets[i] = get_point(point);
        std::memcpy(digits + i * channels, point + 12, channels);
      }
      const TrajectoryError error =
          summary.kind == TrajectoryKind::kDigits
              ? trajectory->set_digit_points(targets, digits, n, channels, first > 0)
              : trajectory->set_waypoints(targets, n, first > 0);
      if (error != TrajectoryError::kOk) return false;
    }
  }
  *settings = summary.settings;
  return true;
}

}  // namespace rig
