#include "rig/model_uploader.hpp"

#include <cstring>

#include "rig/crc32.hpp"

namespace rig {

void ModelUploader::select_boot_model(uint8_t channel_count, RunningModel* running) const {
  const Store::BootRecord record = store_.boot_record();
  if (record.slot != kNoSlot && record.length <= kModelCapacity) {
    const uint8_t* slot = store_.slot(record.slot);
    if (slot != nullptr && crc32(slot, record.length) == record.crc32) {
      Model persisted(ModelImage{slot, record.length});
      if (persisted.loaded() && persisted.channel_count() == channel_count) {
        running->model = persisted;
        running->origin = ModelOrigin::kPersisted;
        running->slot = record.slot;
        return;
      }
    }
  }
  run_compiled_in(running);
}

void ModelUploader::run_compiled_in(RunningModel* running) const {
  running->model = Model(compiled_in_);
  running->origin = running->model.loaded() ? ModelOrigin::kCompiledIn : ModelOrigin::kNone;
  running->slot = kNoSlot;
}

UploadResult ModelUploader::refuse(ModelCheck check) {
  upload_ = Upload{};
  return UploadResult{Error::kModelRejected, check};
}

UploadResult ModelUploader::end(Error error) {
  upload_ = Upload{};
  return UploadResult{error, ModelCheck::kOk};
}

UploadResult ModelUploader::begin(const UploadBegin& request, uint8_t running_slot) {
  if (!store_.present() || (request.persist && !store_.persistent())) return UploadResult{Error::kStorage};
  if (request.length < kModelImageHeaderSize) return refuse(ModelCheck::kHeader);
  if (request.length > kModelCapacity) return refuse(ModelCheck::kTooLarge);
  const Store::BootRecord record = store_.boot_record();
  uint8_t slot = running_slot == 0 ? 1 : 0;
  if (running_slot == kNoSlot && record.slot == 0) slot = 1;
  if (record.slot == slot && !store_.write_boot_record(kNoSlot, 0, 0)) return UploadResult{Error::kStorage};
  upload_ = Upload{};
  upload_.active = true;
  upload_.slot = slot;
  upload_.persist = request.persist;
  upload_.length = request.length;
  upload_.crc32 = request.crc32;
  std::memcpy(upload_.id, request.model_id, kModelIdSize);
  return UploadResult{};
}

UploadResult ModelUploader::chunk(const UploadChunk& chunk) {
  if (!upload_.active) return refuse(ModelCheck::kIncomplete);
  const uint32_t remaining = upload_.length - upload_.received;
  const uint32_t expected = remaining < kFlashPageSize ? remaining : uint32_t(kFlashPageSize);
  if (chunk.offset != upload_.received || chunk.size != expected) return end(Error::kInvalid);
  if (crc32(chunk.data, chunk.size) != chunk.crc32) return refuse(ModelCheck::kChunkCrc);
  if (!store_.write_slot(upload_.slot, chunk.offset, chunk.data, chunk.size)) return end(Error::kStorage);
  // What the flash holds now, not what arrived, is what the board will run.
  if (crc32(store_.slot(upload_.slot) + chunk.offset, chunk.size) != chunk.crc32) {
    return refuse(ModelCheck::kChunkCrc);
  }
  upload_.received += chunk.size;
  return UploadResult{};
}

UploadResult ModelUploader::commit(uint8_t channel_count, const uint8_t* max_digits, RunningModel* running) {
  if (!complete()) return refuse(ModelCheck::kIncomplete);
  const uint8_t* image = store_.slot(upload_.slot);
  if (crc32(image, upload_.length) != upload_.crc32) return refuse(ModelCheck::kCrc);
  ModelCheck check = ModelCheck::kOk;
  const Model candidate(ModelImage{image, upload_.length}, &check);
  if (check != ModelCheck::kOk) return refuse(check);
  if (std::memcmp(candidate.id(), upload_.id, kModelIdSize) != 0) return refuse(ModelCheck::kId);
  if (candidate.channel_count() != channel_count) return refuse(ModelCheck::kChannels);
  // A model trained beyond the board's limits was trained for another rig configuration.
  const ModelTables& t = candidate.tables();
  for (size_t k = 0; k < t.cluster_count; ++k) {
    for (uint8_t i = 0; i < t.channel_count; ++i) {
      if (t.upper[k * t.channel_count + i] > float(max_digits[i])) return refuse(ModelCheck::kLimits);
    }
  }
  if (upload_.persist && !store_.write_boot_record(upload_.slot, upload_.length, upload_.crc32)) {
    return end(Error::kStorage);
  }
  running->model = candidate;
  running->origin = upload_.persist ? ModelOrigin::kPersisted : ModelOrigin::kUploaded;
  running->slot = upload_.slot;
  upload_ = Upload{};
  return UploadResult{};
}

UploadResult ModelUploader::revert(RunningModel* running) {
  upload_ = Upload{};
  if (store_.boot_record().slot != kNoSlot && !store_.write_boot_record(kNoSlot, 0, 0)) {
    return UploadResult{Error::kStorage};
  }
  run_compiled_in(running);
  return UploadResult{};
}

}  // namespace rig
