// The board's persistent state on the Flash port, and its layout (pages of kFlashPageSize):
//
//   [0, 21)     stored-trajectory record 0 }  header page + point data each
//   [21, 42)    stored-trajectory record 1 }  (rig/trajectory_record.hpp); the newer valid counts
//   [42, 44)    two boot records naming the persisted model (the newer valid one counts)
//   [44, 534)   model slot 0 }  a model image each, read in place (memory-mapped):
//   [534, 1024) model slot 1 }  an upload writes the slot the running model is not in
//
// Every write is ordered so that an interruption (power cut, reset) leaves the previous state
// readable: a stored trajectory goes to the record that does not hold the newest valid one,
// data pages first and its header page last; clearing it writes a "cleared" record the same
// way; a boot record goes to the page that does not hold the newest one; a model is named by a
// record only after its slot is complete and checked. A region smaller than kStorePages means
// "no persistent storage".
#pragma once

#include <cstddef>
#include <cstdint>

#include "rig/config.hpp"
#include "rig/hal.hpp"
#include "rig/model_image.hpp"
#include "rig/trajectory_record.hpp"

namespace rig {

constexpr uint8_t kNoSlot = 0xFF;

// The layout above, in pages.
constexpr size_t kTrajectoryFirstPage = 0;
constexpr size_t kBootRecordFirstPage = kTrajectoryFirstPage + kTrajectoryRecords * kTrajectoryRecordPages;
constexpr size_t kModelFirstPage = kBootRecordFirstPage + kBootRecordPages;
static_assert(kBootRecordFirstPage == 42 && kModelFirstPage == 44 && kModelSlotPages == 490,
              "the layout proto/README.md documents");
static_assert(kModelFirstPage + 2 * kModelSlotPages <= kStorePages, "layout beyond the region");

class Store {
 public:
  explicit Store(Flash& flash) : flash_(flash) {}

  bool present() const { return flash_.page_count() >= kStorePages && flash_.data() != nullptr; }
  // What is stored survives a reset (the stored trajectory, a persisted model need it).
  bool persistent() const { return present() && flash_.persistent(); }

  // The stored trajectory: the first page of the newest valid record when it holds a
  // trajectory (nullptr when none is stored: no valid record, or the newest is a cleared one),
  // and what it holds.
  const uint8_t* trajectory(RecordSummary* summary = nullptr) const;
  // Stores `trajectory` in the record that does not hold the newest valid one.
  bool save_trajectory(const Trajectory& trajectory, const PlaySettings& settings,
                       const StoreOptions& options);
  // Nothing stored from now on (a cleared record; no write when nothing is stored).
  bool clear_trajectory();

  // Model slots: the bytes of slot s (kModelCapacity of them, memory-mapped).
  const uint8_t* slot(uint8_t s) const;
  // Writes one page-sized chunk of an image at `offset` (a multiple of kFlashPageSize) into
  // slot s; the rest of a short last chunk is 0xFF.
  bool write_slot(uint8_t s, size_t offset, const uint8_t* data, size_t length);

  // The persisted model: which slot, the image length and its CRC-32, from the newest valid
  // boot record; slot kNoSlot when none.
  struct BootRecord {
    uint32_t sequence;
    uint8_t slot;
    uint32_t length;
    uint32_t crc32;
  };
  BootRecord boot_record() const;
  // Names slot s (or kNoSlot: no persisted model) for the next boots.
  bool write_boot_record(uint8_t s, uint32_t length, uint32_t crc32);

 private:
  const uint8_t* page(size_t index) const { return flash_.data() + index * kFlashPageSize; }
  bool read_record(size_t page_index, BootRecord* record) const;
  // The newest valid trajectory record (kTrajectoryRecords: none), its state and sequence.
  size_t newest_trajectory_record(RecordState* state, uint32_t* sequence, RecordSummary* summary) const;
  // The record a new write goes to, and its sequence number.
  size_t next_trajectory_record(uint32_t* sequence) const;

  Flash& flash_;
};

}  // namespace rig
