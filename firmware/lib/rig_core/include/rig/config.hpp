// Every bound of the firmware core in one place: frame sizes, channel counts, capacities,
// defaults. All buffers in the core are sized from these constants; nothing is allocated.
#pragma once

#include <cstddef>
#include <cstdint>

namespace rig {

constexpr uint32_t kProtocolVersion = 1;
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
constexpr uint8_t kDefaultMaxDigit = 82;          // silicone module; 117 for the McKibben module
constexpr uint32_t kDefaultLinkTimeoutMs = 2000;
constexpr uint32_t kMinLinkTimeoutMs = 50;
constexpr uint32_t kMaxLinkTimeoutMs = 600000;
constexpr uint32_t kBadFramesToFault = 8;         // consecutive bad frames latch a fault

// Trajectories.
constexpr size_t kMaxWaypoints = 256;             // explicit waypoint list capacity
constexpr uint32_t kMaxGeneratedPoints = 10000;   // bound on line/circle/lemniscate point counts
constexpr float kDefaultSpacingMm = 4.0f;
constexpr uint32_t kDefaultDwellMs = 5000;
constexpr float kLemniscateLengthPerRadius = 5.24411510858424f;
constexpr size_t kMaxStoredTrajectory = 80 + kMaxWaypoints * 12;  // blob bytes

}  // namespace rig
