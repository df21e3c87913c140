#include "pty_link.hpp"

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace sim {

PtyLink::~PtyLink() {
  if (slave_ >= 0) ::close(slave_);
  if (master_ >= 0) ::close(master_);
}

bool PtyLink::open(std::string* error) {
  master_ = ::posix_openpt(O_RDWR | O_NOCTTY);
  if (master_ < 0 || ::grantpt(master_) != 0 || ::unlockpt(master_) != 0) {
    *error = std::string("posix_openpt: ") + std::strerror(errno);
    return false;
  }
  const char* name = ::ptsname(master_);
  if (name == nullptr) {
    *error = std::string("ptsname: ") + std::strerror(errno);
    return false;
  }
  slave_path_ = name;
  slave_ = ::open(name, O_RDWR | O_NOCTTY);
  if (slave_ < 0) {
    *error = "open " + slave_path_ + ": " + std::strerror(errno);
    return false;
  }
  // Raw on the slave side: no echo, no line discipline, 0x00 and 0x0A pass untouched. A host
  // that opens the port with pyserial sets raw mode again, which is harmless.
  termios mode{};
  if (::tcgetattr(slave_, &mode) == 0) {
    ::cfmakeraw(&mode);
    ::tcsetattr(slave_, TCSANOW, &mode);
  }
  const int flags = ::fcntl(master_, F_GETFL);
  ::fcntl(master_, F_SETFL, flags | O_NONBLOCK);
  return true;
}

size_t PtyLink::read(uint8_t* buffer, size_t capacity) {
  const ssize_t got = ::read(master_, buffer, capacity);
  return got > 0 ? static_cast<size_t>(got) : 0;
}

size_t PtyLink::write(const uint8_t* data, size_t length) {
  const ssize_t put = ::write(master_, data, length);
  return put > 0 ? static_cast<size_t>(put) : 0;
}

}  // namespace sim
