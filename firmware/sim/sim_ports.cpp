#include "sim_ports.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>
#include <utility>

namespace sim {

ScaledClock::ScaledClock(double time_scale)
    : start_(std::chrono::steady_clock::now()), time_scale_(time_scale) {}

uint32_t ScaledClock::millis() {
  const std::chrono::duration<double, std::milli> real = std::chrono::steady_clock::now() - start_;
  return static_cast<uint32_t>(static_cast<uint64_t>(real.count() * time_scale_));
}

UdpDacTap::UdpDacTap(rig::Clock& clock, int port) : clock_(clock), port_(port) {
  if (port_ > 0) socket_ = ::socket(AF_INET, SOCK_DGRAM, 0);
}

UdpDacTap::~UdpDacTap() {
  if (socket_ >= 0) ::close(socket_);
}

void UdpDacTap::shift_word(uint16_t word12) {
  input_[(word12 >> 9) & 0x7] = static_cast<uint8_t>(word12 & 0xFF);
}

void UdpDacTap::pulse_ldac() {
  for (int i = 0; i < rig::kDacOutputs; ++i) output_[i] = input_[i];
  if (socket_ < 0) return;
  char line[96];
  const int length = std::snprintf(line, sizeof line, "latch %u %u %u %u %u %u %u %u %u\n",
                                   clock_.millis(), output_[0], output_[1], output_[2], output_[3],
                                   output_[4], output_[5], output_[6], output_[7]);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<uint16_t>(port_));
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  // Fire and forget: a listener that is not there yet must not stop the board.
  ::sendto(socket_, line, static_cast<size_t>(length), 0, reinterpret_cast<sockaddr*>(&to),
           sizeof to);
}

FileFlash::~FileFlash() {
  if (fd_ >= 0) ::close(fd_);
}

bool FileFlash::open(std::string* error) {
  constexpr size_t kBytes = sizeof region_;
  if (path_.empty()) {  // memory only, erased
    std::memset(region_, 0xFF, kBytes);
    open_ = true;
    return true;
  }
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    *error = "--store " + path_ + ": " + std::strerror(errno);
    return false;
  }
  // One board per flash: a second virtual Due on the same file would overwrite the first one's
  // pages behind its back. The lock goes with the process (and with this file description).
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    *error = "--store " + path_ + ": " +
             (errno == EWOULDBLOCK ? std::string("in use by another virtual Due (one board per flash file)")
                                   : std::string("cannot lock: ") + std::strerror(errno));
    ::close(fd_);
    fd_ = -1;
    return false;
  }
  struct stat info {};
  ::fstat(fd_, &info);
  if (info.st_size == 0) {  // a new store: erased flash
    std::memset(region_, 0xFF, kBytes);
    if (::pwrite(fd_, region_, kBytes, 0) != static_cast<ssize_t>(kBytes)) {
      *error = "--store " + path_ + ": cannot write: " + std::strerror(errno);
    }
  } else if (static_cast<size_t>(info.st_size) != kBytes) {
    *error = "--store " + path_ + ": " + std::to_string(info.st_size) +
             " bytes, not a flash image of " + std::to_string(kBytes) + " bytes";
  } else if (::pread(fd_, region_, kBytes, 0) != static_cast<ssize_t>(kBytes)) {
    *error = "--store " + path_ + ": cannot read: " + std::strerror(errno);
  }
  if (!error->empty()) {
    ::close(fd_);
    fd_ = -1;
    return false;
  }
  open_ = true;
  return true;
}

bool FileFlash::write_page(size_t page, const uint8_t* bytes) {
  if (!open_ || page >= rig::kStorePages) return false;
  uint8_t* target = region_ + page * rig::kFlashPageSize;
  std::memcpy(target, bytes, rig::kFlashPageSize);
  if (fd_ < 0) return true;  // memory only
  const off_t offset = static_cast<off_t>(page * rig::kFlashPageSize);
  return ::pwrite(fd_, target, rig::kFlashPageSize, offset) ==
         static_cast<ssize_t>(rig::kFlashPageSize);
}

bool FileInput::active() {
  const auto now = std::chrono::steady_clock::now();
  if (now - checked_ >= std::chrono::milliseconds(5)) {
    checked_ = now;
    struct stat info {};
    active_ = ::stat(path_.c_str(), &info) == 0;
  }
  return active_;
}

}  // namespace sim
