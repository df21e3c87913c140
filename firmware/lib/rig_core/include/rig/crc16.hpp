// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0. Check value over
// ASCII "123456789" is 0x29B1. Appended to every frame payload low byte first.
#pragma once

#include <cstddef>
#include <cstdint>

namespace rig {

uint16_t crc16_ccitt_false(const uint8_t* data, size_t length);

}  // namespace rig
