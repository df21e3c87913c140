// Every bound of the firmware core in one place: frame sizes, channel counts, capacities,
// defaults. All buffers in the core are sized from these constants; nothing is allocated.
// The host's copy (host/firmware_constants.py, with model_image.hpp's and model.hpp's) is
// generated from this file by scripts/firmware-constants: a test fails while it is stale, and
// checks every value against the compiler's.
#pragma once

#include <cstddef>
#include <cstdint>

namespace rig {

constexpr uint32_t kProtocolVersion = 2;
constexpr const char* kFirmwareVersion = "0.1.0";

// Channels: a channel is one pressure regulator; the channel map sends it to a DAC output.
constexpr uint8_t kMaxChannels = 8;       // the TLC5628 has 8 outputs (DACA..DACH)
constexpr uint8_t kDacOutputs = 8;
constexpr uint8_t kDefaultChannelCount = 3;  // three bellows chambers

// Framing: frame = COBS(payload || crc16) 0x00.
constexpr size_t kMaxPayload = 384;
constexpr size_t kCrcSize = 2;
constexpr size_t kMaxDecodedFrame = kMaxPayload + kCrcSize;  // 386
// COBS adds one byte per started 254-byte block.
constexpr size_t kMaxEncodedFrame = kMaxDecodedFrame + (kMaxDecodedFrame + 253) / 254;  // 388
constexpr size_t kRxRingSize = 512;      // bytes buffered between link reads and the assembler
constexpr size_t kTxRingSize = 1024;     // bytes queued for a link that accepts them slowly
constexpr size_t kDeferredTelemetrySize = 512;  // telemetry one request may cause (Play: 2)
constexpr int kMaxFramesPerPoll = 4;     // bounded work per loop pass

// Safety.
// The thesis' two modules (section 4.2.2): 15 % below the limit pressure of the silicone
// module, 117 for the McKibben module after it ruptured. The board starts at the silicone one;
// the host's module presets (host set-limits, the rig settings) are these.
constexpr uint8_t kSiliconeMaxDigit = 82;
constexpr uint8_t kMckibbenMaxDigit = 117;
constexpr uint8_t kDefaultMaxDigit = kSiliconeMaxDigit;
constexpr uint32_t kDefaultLinkTimeoutMs = 2000;
constexpr uint32_t kMinLinkTimeoutMs = 50;
constexpr uint32_t kMaxLinkTimeoutMs = 600000;
constexpr uint32_t kBadFramesToFault = 8;         // consecutive bad frames latch a fault

constexpr uint32_t kDefaultEstopDebounceMs = 10;  // the e-stop input must hold this long

// Trajectories.
constexpr size_t kMaxWaypoints = 256;             // explicit waypoint list capacity
constexpr uint32_t kMaxGeneratedPoints = 10000;   // bound on line/circle/lemniscate point counts
constexpr float kDefaultSpacingMm = 4.0f;
constexpr uint32_t kDefaultDwellMs = 5000;
// Playback bounds. Elapsed times are unsigned differences of a wrapping millisecond clock, so
// they are exact for any dwell below 2^31 ms; one hour keeps every accepted value far inside.
constexpr uint32_t kMaxDwellMs = 3600000;
constexpr uint32_t kMaxLoops = 100000;
constexpr float kLemniscateLengthPerRadius = 5.24411510858424f;
// The vented rest before point 0 of every loop (PlaySettings.rest_ms): bounded like a dwell.
constexpr uint32_t kMaxRestMs = kMaxDwellMs;

// The stored trajectory (rig/trajectory_record.hpp): one, in two alternating records so a cut
// write never loses the previous one. A record is a header page and the point data: at most
// kMaxStoredPoints points of a target (3 x f32) and one digit byte per channel.
constexpr size_t kMaxStoredPoints = kMaxWaypoints;
constexpr size_t kStoredPointMaxBytes = 12 + kMaxChannels;
constexpr size_t kStoredNameSize = 16;  // a label of up to 15 printable ASCII characters

// The non-volatile store (rig/store.hpp): the Flash port's region, in 256-byte pages. The Due
// maps all of flash bank 1 (256 KB); the virtual Due a file of the same size.
constexpr size_t kFlashPageSize = 256;
constexpr size_t kStorePages = 1024;
constexpr size_t kTrajectoryRecordPages =
    1 + (kMaxStoredPoints * kStoredPointMaxBytes + kFlashPageSize - 1) / kFlashPageSize;  // 21
constexpr size_t kTrajectoryRecords = 2;      // the newer valid one counts
constexpr size_t kBootRecordPages = 2;        // two copies, so a torn write leaves the other
constexpr size_t kModelSlotPages = 490;       // each of the two model slots: 125,440 bytes
constexpr size_t kModelCapacity = kModelSlotPages * kFlashPageSize;
static_assert(kTrajectoryRecords * kTrajectoryRecordPages + kBootRecordPages + 2 * kModelSlotPages <=
                  kStorePages,
              "the store layout does not fit the flash region");

// Model tables (rig/model_image.hpp): bounds of what the board evaluates.
constexpr uint16_t kMaxModelClusters = 255;     // cluster numbers are bytes
constexpr uint8_t kMaxRefineOrder = 3;          // forward polynomial refined on board
constexpr uint8_t kMaxCandidates = 8;           // clusters tried per target (per tree leaf)
constexpr uint8_t kMaxRefineIterations = 32;
constexpr uint8_t kMaxQuantizeChannels = 4;     // 2^N floor/ceil neighbours up to N = 4

}  // namespace rig
