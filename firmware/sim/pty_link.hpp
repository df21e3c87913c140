// The virtual Due's host link: the master side of a pseudo-terminal in raw, non-blocking mode.
// The host opens the slave path (printed on stdout) exactly like a serial port.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "rig/hal.hpp"

namespace sim {

class PtyLink final : public rig::ByteStream {
 public:
  PtyLink() = default;
  ~PtyLink();
  PtyLink(const PtyLink&) = delete;
  PtyLink& operator=(const PtyLink&) = delete;

  // Opens the pty; on failure returns false and sets *error.
  bool open(std::string* error);
  const std::string& slave_path() const { return slave_path_; }

  size_t read(uint8_t* buffer, size_t capacity) override;
  size_t write(const uint8_t* data, size_t length) override;

 private:
  int master_ = -1;
  int slave_ = -1;  // held open so the master never sees a hang-up between host sessions
  std::string slave_path_;
};

}  // namespace sim
