#include <Arduino.h>
#include <string.h>

#include "due_hal/due_ports.hpp"
#include "rig/config.hpp"
#include "rig/crc16.hpp"

namespace due_hal {

namespace {

constexpr uint32_t kMagic = 0x52494742;  // "RIGB"
constexpr uint32_t kPageSize = IFLASH1_PAGE_SIZE;  // 256 bytes
constexpr uint32_t kPages = 16;                    // 4 KB: header + kMaxStoredTrajectory
constexpr uint32_t kFirstPage = IFLASH1_NB_OF_PAGES - kPages;
constexpr uint32_t kFcmdEraseWritePage = 0x03;
constexpr uint32_t kFkey = 0x5A;

struct Header {
  uint32_t magic;
  uint32_t length;
  uint32_t crc;  // CRC-16/CCITT-FALSE of the blob, in the low half
};
static_assert(sizeof(Header) + rig::kMaxStoredTrajectory <= kPages * kPageSize,
              "the stored trajectory does not fit the reserved flash pages");

const uint8_t* region() { return reinterpret_cast<const uint8_t*>(IFLASH1_ADDR + kFirstPage * kPageSize); }

// Copies one page into the EEFC's latch buffer (any write inside the page's addresses) and
// erases + programs it. Runs from bank 0 while bank 1 is busy, so no RAM function is needed.
bool write_page(uint32_t page, const uint8_t* data) {
  volatile uint32_t* target =
      reinterpret_cast<volatile uint32_t*>(IFLASH1_ADDR + (kFirstPage + page) * kPageSize);
  for (uint32_t i = 0; i < kPageSize / 4; ++i) {
    uint32_t word;
    memcpy(&word, data + 4 * i, 4);
    target[i] = word;
  }
  EFC1->EEFC_FCR = EEFC_FCR_FKEY(kFkey) | EEFC_FCR_FARG(kFirstPage + page) |
                   EEFC_FCR_FCMD(kFcmdEraseWritePage);
  uint32_t status;
  do {
    status = EFC1->EEFC_FSR;
  } while ((status & EEFC_FSR_FRDY) == 0);
  return (status & (EEFC_FSR_FCMDE | EEFC_FSR_FLOCKE)) == 0;
}

}  // namespace

size_t FlashBlobStore::load(uint8_t* buffer, size_t capacity) {
  Header header;
  memcpy(&header, region(), sizeof header);
  if (header.magic != kMagic || header.length == 0 || header.length > capacity ||
      header.length > kPages * kPageSize - sizeof header) {
    return 0;
  }
  memcpy(buffer, region() + sizeof header, header.length);
  if (rig::crc16_ccitt_false(buffer, header.length) != (header.crc & 0xFFFFu)) return 0;
  return header.length;
}

bool FlashBlobStore::save(const uint8_t* data, size_t length) {
  if (length == 0 || length > kPages * kPageSize - sizeof(Header)) return false;
  const Header header = {kMagic, static_cast<uint32_t>(length),
                         rig::crc16_ccitt_false(data, length)};
  // Six wait states while programming, as Atmel's flash driver sets for the EEFC at 84 MHz.
  EFC1->EEFC_FMR = (EFC1->EEFC_FMR & ~EEFC_FMR_FWS_Msk) | EEFC_FMR_FWS(6);
  // Pages are assembled one at a time (header first); the header page is written last so an
  // interrupted save leaves no valid-looking header over a torn blob.
  const size_t total = sizeof header + length;
  const uint32_t pages = (total + kPageSize - 1) / kPageSize;
  uint8_t page_buffer[kPageSize];
  for (uint32_t step = 0; step < pages; ++step) {
    const uint32_t page = pages - 1 - step;
    memset(page_buffer, 0xFF, sizeof page_buffer);
    for (uint32_t i = 0; i < kPageSize; ++i) {
      const size_t offset = page * kPageSize + i;
      if (offset < sizeof header) {
        page_buffer[i] = reinterpret_cast<const uint8_t*>(&header)[offset];
      } else if (offset < total) {
        page_buffer[i] = data[offset - sizeof header];
      }
    }
    if (!write_page(page, page_buffer)) return false;
  }
  return true;
}

}  // namespace due_hal
