#include "sim_ports.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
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

size_t FileBlobStore::load(uint8_t* buffer, size_t capacity) {
  if (path_.empty()) return 0;
  std::FILE* file = std::fopen(path_.c_str(), "rb");
  if (file == nullptr) return 0;
  const size_t got = std::fread(buffer, 1, capacity, file);
  const bool fits = std::fgetc(file) == EOF;  // a blob larger than capacity does not fit
  std::fclose(file);
  return fits ? got : 0;
}

bool FileBlobStore::save(const uint8_t* data, size_t length) {
  if (path_.empty()) return false;
  // Write then rename, so a crash leaves the old blob or the new one, never half of one.
  const std::string temporary = path_ + ".tmp";
  std::FILE* file = std::fopen(temporary.c_str(), "wb");
  if (file == nullptr) return false;
  const bool written = std::fwrite(data, 1, length, file) == length;
  const bool closed = std::fclose(file) == 0;
  if (!written || !closed) return false;
  return std::rename(temporary.c_str(), path_.c_str()) == 0;
}

}  // namespace sim
