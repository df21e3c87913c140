#include "rig/store.hpp"

#include <cstring>

#include "rig/crc32.hpp"

namespace rig {
namespace {

constexpr uint32_t kRecordMagic = 0x31424752u;      // "RGB1"

void put_u32(uint8_t* p, uint32_t v) {
  p[0] = uint8_t(v);
  p[1] = uint8_t(v >> 8);
  p[2] = uint8_t(v >> 16);
  p[3] = uint8_t(v >> 24);
}
uint32_t get_u32(const uint8_t* p) {
  return uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | (uint32_t(p[3]) << 24);
}

// Boot record page: magic | sequence | slot (u32) | length | image crc32 | record crc32 of
// the 20 bytes before it. An erased (0xFF) or torn page fails the magic or the CRC.
constexpr size_t kRecordBytes = 24;

}  // namespace

size_t Store::newest_trajectory_record(RecordState* state, uint32_t* sequence,
                                       RecordSummary* summary) const {
  size_t newest = kTrajectoryRecords;
  if (!present()) return newest;
  for (size_t r = 0; r < kTrajectoryRecords; ++r) {
    uint32_t s = 0;
    RecordSummary candidate;
    const RecordState found =
        rig::read_record(page(kTrajectoryFirstPage + r * kTrajectoryRecordPages), &s, &candidate);
    // Sequence numbers grow by one per write; compare them wrap-safely.
    if (found != RecordState::kInvalid &&
        (newest == kTrajectoryRecords || int32_t(s - *sequence) > 0)) {
      newest = r;
      *state = found;
      *sequence = s;
      if (summary != nullptr) *summary = candidate;
    }
  }
  return newest;
}

size_t Store::next_trajectory_record(uint32_t* sequence) const {
  RecordState state = RecordState::kInvalid;
  uint32_t newest_sequence = 0;
  const size_t newest = newest_trajectory_record(&state, &newest_sequence, nullptr);
  if (newest == kTrajectoryRecords) {
    *sequence = 1;
    return 0;
  }
  *sequence = newest_sequence + 1;
  return (newest + 1) % kTrajectoryRecords;  // never the newest valid record
}

const uint8_t* Store::trajectory(RecordSummary* summary) const {
  RecordState state = RecordState::kInvalid;
  uint32_t sequence = 0;
  RecordSummary found;
  const size_t newest = newest_trajectory_record(&state, &sequence, &found);
  if (newest == kTrajectoryRecords || state != RecordState::kTrajectory) return nullptr;
  if (summary != nullptr) *summary = found;
  return page(kTrajectoryFirstPage + newest * kTrajectoryRecordPages);
}

bool Store::save_trajectory(const Trajectory& trajectory, const PlaySettings& settings,
                            const StoreOptions& options) {
  const size_t length = record_data_length(trajectory);
  if (!present() || !trajectory.loaded() || length > (kTrajectoryRecordPages - 1) * kFlashPageSize) {
    return false;
  }
  uint32_t sequence = 0;
  const size_t first = kTrajectoryFirstPage + next_trajectory_record(&sequence) * kTrajectoryRecordPages;
  uint8_t buffer[kFlashPageSize];
  uint32_t data_crc = 0;
  // The data pages first, the header page (with both CRCs) last: until it is written the
  // record reads as invalid, and the newest valid one (the previous trajectory) still counts.
  for (size_t offset = 0; offset < length; offset += kFlashPageSize) {
    const size_t n = length - offset < kFlashPageSize ? length - offset : kFlashPageSize;
    std::memset(buffer, 0xFF, sizeof buffer);
    record_data(trajectory, offset, buffer, n);
    data_crc = crc32_update(data_crc, buffer, n);
    if (!flash_.write_page(first + 1 + offset / kFlashPageSize, buffer)) return false;
  }
  encode_record_header(trajectory, settings, options, sequence, data_crc, buffer);
  return flash_.write_page(first, buffer);
}

bool Store::clear_trajectory() {
  if (!present()) return false;
  if (trajectory() == nullptr) return true;  // nothing stored: no flash write
  uint32_t sequence = 0;
  const size_t first = kTrajectoryFirstPage + next_trajectory_record(&sequence) * kTrajectoryRecordPages;
  uint8_t buffer[kFlashPageSize];
  encode_cleared_header(sequence, buffer);
  return flash_.write_page(first, buffer);
}

const uint8_t* Store::slot(uint8_t s) const {
  if (!present() || s > 1) return nullptr;
  return page(kModelFirstPage + size_t{s} * kModelSlotPages);
}

bool Store::write_slot(uint8_t s, size_t offset, const uint8_t* data, size_t length) {
  if (!present() || s > 1 || offset % kFlashPageSize != 0 || length > kFlashPageSize ||
      offset + length > kModelCapacity) {
    return false;
  }
  uint8_t buffer[kFlashPageSize];
  std::memset(buffer, 0xFF, sizeof buffer);
  std::memcpy(buffer, data, length);
  return flash_.write_page(kModelFirstPage + size_t{s} * kModelSlotPages + offset / kFlashPageSize,
                           buffer);
}

bool Store::read_record(size_t page_index, BootRecord* record) const {
  const uint8_t* p = page(page_index);
  if (get_u32(p) != kRecordMagic || get_u32(p + 20) != crc32(p, 20)) return false;
  const uint32_t slot_number = get_u32(p + 8);
  if (slot_number > 1 && slot_number != kNoSlot) return false;
  record->sequence = get_u32(p + 4);
  record->slot = static_cast<uint8_t>(slot_number);
  record->length = get_u32(p + 12);
  record->crc32 = get_u32(p + 16);
  return true;
}

Store::BootRecord Store::boot_record() const {
  BootRecord newest{0, kNoSlot, 0, 0};
  if (!present()) return newest;
  bool found = false;
  for (size_t i = 0; i < kBootRecordPages; ++i) {
    BootRecord record;
    // Sequence numbers grow by one per write; compare them wrap-safely.
    if (read_record(kBootRecordFirstPage + i, &record) &&
        (!found || int32_t(record.sequence - newest.sequence) > 0)) {
      newest = record;
      found = true;
    }
  }
  return newest;
}

bool Store::write_boot_record(uint8_t s, uint32_t length, uint32_t image_crc) {
  if (!present()) return false;
  // The new record replaces the older copy (or an invalid one), never the newest valid one.
  size_t target = kBootRecordFirstPage;
  uint32_t sequence = 1;
  BootRecord records[kBootRecordPages];
  bool valid[kBootRecordPages];
  for (size_t i = 0; i < kBootRecordPages; ++i) valid[i] = read_record(kBootRecordFirstPage + i, &records[i]);
  if (valid[0] && valid[1]) {
    const bool first_newer = int32_t(records[0].sequence - records[1].sequence) > 0;
    target = kBootRecordFirstPage + (first_newer ? 1 : 0);
    sequence = (first_newer ? records[0].sequence : records[1].sequence) + 1;
  } else if (valid[0] || valid[1]) {
    const size_t newest = valid[0] ? 0 : 1;
    target = kBootRecordFirstPage + (1 - newest);
    sequence = records[newest].sequence + 1;
  }
  uint8_t buffer[kFlashPageSize];
  std::memset(buffer, 0xFF, sizeof buffer);
  put_u32(buffer, kRecordMagic);
  put_u32(buffer + 4, sequence);
  put_u32(buffer + 8, s == kNoSlot ? kNoSlot : s);
  put_u32(buffer + 12, length);
  put_u32(buffer + 16, image_crc);
  put_u32(buffer + 20, crc32(buffer, 20));
  static_assert(kRecordBytes <= kFlashPageSize, "record fits a page");
  return flash_.write_page(target, buffer);
}

}  // namespace rig
