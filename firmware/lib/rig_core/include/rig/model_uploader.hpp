// The model the board runs, where it comes from, and the chunked upload that replaces it
// (proto/README.md, "Model upload"): ModelBegin, one ModelChunk per flash page in order,
// ModelCommit; ModelRevert returns to the compiled-in model.
//
// An image goes straight into the store's model slot the running model is not in, and runs only
// after a commit whose checks all pass: the whole image's CRC-32, every check of the parser, the
// id ModelBegin announced, the board's channel count and its max digits. A persisted upload is
// named by the store's boot record, which is written last, so a reset at any moment boots either
// the previous model or the new one, complete. Any refusal ends the upload: the host starts
// again with ModelBegin. No protobuf here: rig/protocol.hpp converts the requests.
#pragma once

#include <cstddef>
#include <cstdint>

#include "rig/config.hpp"
#include "rig/error.hpp"
#include "rig/model.hpp"
#include "rig/model_image.hpp"
#include "rig/store.hpp"

namespace rig {

// Where the running model comes from (rig.ModelOrigin; wire_enums.cpp checks the values).
enum class ModelOrigin : uint8_t { kNone = 0, kCompiledIn = 1, kUploaded = 2, kPersisted = 3 };

struct RunningModel {
  Model model;
  ModelOrigin origin = ModelOrigin::kNone;
  uint8_t slot = kNoSlot;  // the store slot it lies in (kNoSlot: compiled in)
};

// A refusal names the check that failed when the error is Error::kModelRejected.
struct UploadResult {
  Error error = Error::kOk;
  ModelCheck check = ModelCheck::kOk;
};

struct UploadBegin {
  uint32_t length = 0;  // bytes of the whole image
  uint32_t crc32 = 0;   // of the whole image
  uint8_t model_id[kModelIdSize] = {};
  bool persist = false;  // run it after a reset too
};

struct UploadChunk {
  uint32_t offset = 0;  // the next expected offset
  const uint8_t* data = nullptr;
  size_t size = 0;      // kFlashPageSize, or the rest of the image for the last chunk
  uint32_t crc32 = 0;   // of data
};

class ModelUploader {
 public:
  ModelUploader(Store& store, const ModelImage& compiled_in) : store_(store), compiled_in_(compiled_in) {}

  // The model a reset runs: a persisted upload if its boot record names a slot whose bytes still
  // have the recorded CRC and pass every check for `channel_count` channels; anything else (none,
  // a torn upload, a board with other channels) falls back to the compiled-in model.
  void select_boot_model(uint8_t channel_count, RunningModel* running) const;

  bool active() const { return upload_.active; }
  bool complete() const { return upload_.active && upload_.received == upload_.length; }
  uint32_t received() const { return upload_.received; }
  uint32_t length() const { return upload_.length; }

  // Starts an upload into the slot `running_slot` is not in (withdrawing that slot's boot record
  // first, so a reset during the upload boots the compiled-in model, never a half-written one).
  UploadResult begin(const UploadBegin& request, uint8_t running_slot);
  // Writes the next chunk to flash and checks what the flash then holds.
  UploadResult chunk(const UploadChunk& chunk);
  // Checks the complete image against the board (`channel_count` channels, its `max_digits`);
  // when every check passes it becomes *running (and, persisted, the model of the next boots).
  UploadResult commit(uint8_t channel_count, const uint8_t* max_digits, RunningModel* running);
  // Ends any upload, forgets a persisted model and makes the compiled-in one *running.
  UploadResult revert(RunningModel* running);

 private:
  struct Upload {
    bool active = false;
    uint8_t slot = kNoSlot;
    bool persist = false;
    uint32_t length = 0;
    uint32_t crc32 = 0;
    uint32_t received = 0;
    uint8_t id[kModelIdSize] = {};
  };

  UploadResult refuse(ModelCheck check);
  UploadResult end(Error error);
  void run_compiled_in(RunningModel* running) const;

  Store& store_;
  ModelImage compiled_in_;
  Upload upload_;
};

}  // namespace rig
