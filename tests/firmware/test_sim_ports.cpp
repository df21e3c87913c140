// The virtual Due's ports: the DAC datagram format the simulated robot parses, the file
// flash, and bytes through the pseudo-terminal in both directions.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "board_fakes.hpp"
#include "flash_contract.hpp"
#include "pty_link.hpp"
#include "rig/tlc5628.hpp"
#include "sim_ports.hpp"

namespace {

class UdpListener {
 public:
  UdpListener() {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in at{};
    at.sin_family = AF_INET;
    at.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd_, reinterpret_cast<sockaddr*>(&at), sizeof at);
    socklen_t length = sizeof at;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&at), &length);
    port_ = ntohs(at.sin_port);
  }
  ~UdpListener() { ::close(fd_); }
  int port() const { return port_; }
  std::string receive() {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, 1000) != 1) return "";
    char buffer[256];
    const ssize_t n = ::recv(fd_, buffer, sizeof buffer, 0);
    return n > 0 ? std::string(buffer, static_cast<size_t>(n)) : "";
  }

 private:
  int fd_ = -1;
  int port_ = 0;
};

TEST(UdpDacTap, PublishesEveryLatchAfterTheChannelMap) {
  UdpListener listener;
  rig_test::FakeClock clock;
  clock.now = 1234;
  sim::UdpDacTap tap(clock, listener.port());
  rig::DacConfig config;
  config.dac_output[0] = 7;  // regulator 0 on DACH
  rig::Tlc5628 dac(tap, config);
  const uint8_t codes[3] = {10, 200, 3};
  dac.write_channels(codes);
  EXPECT_EQ(listener.receive(), "latch 1234 0 200 3 0 0 0 0 10\n");
  // Words shifted without LDAC change nothing visible.
  tap.shift_word(rig::tlc5628_word(1, rig::DacRange::kTimesOne, 99));
  EXPECT_EQ(tap.outputs()[1], 200);
  tap.pulse_ldac();
  EXPECT_EQ(listener.receive(), "latch 1234 0 99 3 0 0 0 0 10\n");
}

TEST(FileFlash, CreatesAnErasedImageAndKeepsPagesAcrossReopening) {
  char path[] = "/tmp/rig_flash_XXXXXX";
  const int fd = ::mkstemp(path);
  ASSERT_GE(fd, 0);
  ::close(fd);  // an empty file: a new, erased store
  uint8_t page[rig::kFlashPageSize];
  for (size_t i = 0; i < sizeof page; ++i) page[i] = static_cast<uint8_t>(i * 7);
  {
    auto flash = std::make_unique<sim::FileFlash>(path);  // 256 KB: not on the stack
    std::string error;
    ASSERT_TRUE(flash->open(&error)) << error;
    ASSERT_EQ(flash->page_count(), rig::kStorePages);
    EXPECT_EQ(flash->data()[0], 0xFF);
    EXPECT_EQ(flash->data()[rig::kStorePages * rig::kFlashPageSize - 1], 0xFF);
    ASSERT_TRUE(flash->write_page(700, page));
    EXPECT_EQ(std::memcmp(flash->data() + 700 * rig::kFlashPageSize, page, sizeof page), 0);
    EXPECT_FALSE(flash->write_page(rig::kStorePages, page));
  }
  auto reopened = std::make_unique<sim::FileFlash>(path);  // a new process on the same file
  std::string error;
  ASSERT_TRUE(reopened->open(&error)) << error;
  EXPECT_EQ(std::memcmp(reopened->data() + 700 * rig::kFlashPageSize, page, sizeof page), 0);
  EXPECT_EQ(reopened->data()[699 * rig::kFlashPageSize], 0xFF);
  std::remove(path);
}

TEST(FileFlash, OneBoardAtATimeOwnsAFlashFile) {
  char path[] = "/tmp/rig_flash_XXXXXX";
  const int fd = ::mkstemp(path);
  ASSERT_GE(fd, 0);
  ::close(fd);
  std::string error;
  auto first = std::make_unique<sim::FileFlash>(path);
  ASSERT_TRUE(first->open(&error)) << error;
  auto second = std::make_unique<sim::FileFlash>(path);
  EXPECT_FALSE(second->open(&error));
  EXPECT_NE(error.find("in use by another virtual Due"), std::string::npos) << error;
  EXPECT_EQ(second->page_count(), 0u);
  first.reset();  // the first board is gone: its lock with it
  auto third = std::make_unique<sim::FileFlash>(path);
  error.clear();
  EXPECT_TRUE(third->open(&error)) << error;
  std::remove(path);
}

TEST(FileFlash, RefusesAFileThatIsNotAFlashImageAndWithoutOneKeepsPagesInMemory) {
  char path[] = "/tmp/rig_flash_XXXXXX";
  const int fd = ::mkstemp(path);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::write(fd, "RGT1 old blob", 13), 13);  // e.g. a blob file of an older version
  ::close(fd);
  static sim::FileFlash flash(path);
  std::string error;
  EXPECT_FALSE(flash.open(&error));
  EXPECT_NE(error.find("not a flash image"), std::string::npos) << error;
  EXPECT_EQ(flash.page_count(), 0u);
  std::remove(path);

  static sim::FileFlash memory("");  // no --store: pages in memory, nothing kept
  EXPECT_TRUE(memory.open(&error));
  EXPECT_EQ(memory.page_count(), rig::kStorePages);
  EXPECT_FALSE(memory.persistent());
  uint8_t page[rig::kFlashPageSize] = {};
  EXPECT_TRUE(memory.write_page(3, page));
  EXPECT_EQ(memory.data()[3 * rig::kFlashPageSize], 0);
  EXPECT_EQ(memory.data()[4 * rig::kFlashPageSize], 0xFF);
}

// The virtual Due's flash file under the same rig::Flash contract as the Due's EEFC flash.
struct FileFlashFactory {
  static constexpr size_t kPages = rig::kStorePages;
  FileFlashFactory() {
    char name[] = "/tmp/rig_flash_contract_XXXXXX";
    const int fd = ::mkstemp(name);
    ::close(fd);
    path = name;
  }
  ~FileFlashFactory() { std::remove(path.c_str()); }
  rig::Flash& power_cycle() {
    flash.reset();  // the old process is gone before the new one opens the file
    flash = std::make_unique<sim::FileFlash>(path);
    std::string error;
    EXPECT_TRUE(flash->open(&error)) << error;
    return *flash;
  }
  bool fail_writes(bool) { return false; }  // a local file cannot be made to fail on cue
  std::string path;
  std::unique_ptr<sim::FileFlash> flash;
};
INSTANTIATE_TYPED_TEST_SUITE_P(FileFlash, FlashContract, ::testing::Types<FileFlashFactory>);

TEST(PtyLink, CarriesBytesBothWaysUnaltered) {
  sim::PtyLink link;
  std::string error;
  ASSERT_TRUE(link.open(&error)) << error;
  const int host = ::open(link.slave_path().c_str(), O_RDWR | O_NOCTTY);
  ASSERT_GE(host, 0);
  termios mode{};
  ::tcgetattr(host, &mode);
  ::cfmakeraw(&mode);
  ::tcsetattr(host, TCSANOW, &mode);

  const uint8_t to_board[] = {0x00, 0x0A, 0x0D, 0x03, 0x11, 0xFF};
  ASSERT_EQ(::write(host, to_board, sizeof to_board), static_cast<ssize_t>(sizeof to_board));
  uint8_t got[16];
  size_t n = 0;
  for (int i = 0; i < 200 && n < sizeof to_board; ++i) {
    n += link.read(got + n, sizeof got - n);
    if (n < sizeof to_board) ::usleep(1000);
  }
  ASSERT_EQ(n, sizeof to_board);
  EXPECT_EQ(0, std::memcmp(got, to_board, n));

  const uint8_t to_host[] = {0x0A, 0x00, 0x04, 0x0D};
  EXPECT_EQ(link.write(to_host, sizeof to_host), sizeof to_host);
  pollfd p{host, POLLIN, 0};
  ASSERT_EQ(::poll(&p, 1, 1000), 1);
  EXPECT_EQ(::read(host, got, sizeof got), static_cast<ssize_t>(sizeof to_host));
  EXPECT_EQ(0, std::memcmp(got, to_host, sizeof to_host));
  EXPECT_EQ(link.read(got, sizeof got), 0u);  // non-blocking when nothing is there
  ::close(host);
}

}  // namespace
