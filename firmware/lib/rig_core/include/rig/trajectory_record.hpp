// The stored trajectory's byte layout in flash: one record = a header page and the point data
// in the pages after it (proto/README.md, "The store"). Little-endian throughout.
//
// Header page (256 bytes):
//   0  magic "RGTR"        4  sequence (u32: of two valid records the newer counts)
//   8  format version 1    9  content: 0 cleared (nothing stored), 1 a trajectory
//   10 kind: 0 targets, 1 digits          11 flags: bit 0 plays at power-up, others 0
//   12 shape (0..3; digits: 0)            13 channels (digits: 1..8; targets: 0)
//   14 u16 points in the data (waypoints or digit points; a generated shape: 0)
//   16 u32 data length = points x (12 + channels)    20 u32 CRC-32 of the data
//   24 dwell_ms   28 loops   32 rest_ms    (u32 each)
//   36 12 x f32 shape parameters: start, direction, centre, radius, rotation_x_deg, spacing
//   84 name: 16 bytes, printable ASCII, NUL-padded (at most 15 characters)
//   100 learned: 1 when bytes 104..139 hold what the learning recorded, else 0 (101..103: 0)
//   104 model id (16 bytes)   120 u32 passes   124 u32 kept pass
//   128 f32 error mean at the kept pass, mm   132 f32 error max, mm
//   136..251 zero             252 u32 CRC-32 of bytes 0..251
// Data: per point the target x, y, z (f32), then one digit byte per channel (digits kind).
// The last data page is padded with 0xFF.
#pragma once

#include <cstddef>
#include <cstdint>

#include "rig/config.hpp"
#include "rig/model_image.hpp"
#include "rig/playback.hpp"
#include "rig/trajectory.hpp"

namespace rig {

// What a learning pass recorded with the commands it found (host learn-trajectory).
struct Learning {
  uint8_t model_id[kModelIdSize] = {};  // the model the learning started from (zeros: none)
  uint32_t passes = 0;
  uint32_t kept_pass = 0;               // 1..passes: the pass whose commands are stored
  float error_mean_mm = 0;              // the tip error measured at the kept pass
  float error_max_mm = 0;
};

// What a store request adds to the trajectory it stores.
struct StoreOptions {
  bool boot = false;                  // play it standalone after every reset
  char name[kStoredNameSize] = {};    // printable ASCII, NUL-terminated
  bool learned = false;               // `learning` holds
  Learning learning;
};

// What a valid record holds, read without loading it.
struct RecordSummary {
  TrajectoryKind kind = TrajectoryKind::kTargets;
  Shape shape = Shape::kWaypoints;
  uint8_t channels = 0;      // digits kind
  uint32_t point_count = 0;  // the points it plays (a shape: its generated count)
  PlaySettings settings;     // dwell, loops, rest (standalone is not stored: a stored one always is)
  StoreOptions options;
};

enum class RecordState : uint8_t { kInvalid, kCleared, kTrajectory };

// True for a name of at most kStoredNameSize - 1 printable ASCII characters, NUL-terminated.
bool valid_stored_name(const char* name, size_t capacity);

// The data bytes of a trajectory's record (0 for a generated shape) and bytes
// [offset, offset + length) of them.
size_t record_data_length(const Trajectory& trajectory);
void record_data(const Trajectory& trajectory, size_t offset, uint8_t* out, size_t length);

// The header page of a trajectory record, or of a cleared record (nothing stored).
void encode_record_header(const Trajectory& trajectory, const PlaySettings& settings,
                          const StoreOptions& options, uint32_t sequence, uint32_t data_crc,
                          uint8_t out[kFlashPageSize]);
void encode_cleared_header(uint32_t sequence, uint8_t out[kFlashPageSize]);

// Checks a record lying at `pages` (kTrajectoryRecordPages pages, read in place): magic,
// version, both CRC-32s and every field's bounds. Fills sequence and, for a trajectory, summary.
RecordState read_record(const uint8_t* pages, uint32_t* sequence, RecordSummary* summary);

// Loads a valid trajectory record into `trajectory` and `settings` (standalone set); false,
// nothing changed, when it is not one.
bool load_record(const uint8_t* pages, Trajectory* trajectory, PlaySettings* settings);

}  // namespace rig
