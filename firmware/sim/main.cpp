// The virtual Due: the real rig::Board main loop behind a pseudo-terminal, with the DAC latches
// published over UDP. Usage and semantics: firmware/sim/README.md.
#include <fcntl.h>
#include <poll.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "pty_link.hpp"
#include "rig/board.hpp"
#include "rig/model.hpp"
#include "sim_ports.hpp"

namespace {

volatile std::sig_atomic_t stop_requested = 0;
void on_signal(int) { stop_requested = 1; }

struct Options {
  int dac_udp_port = 0;
  double time_scale = 1.0;
  std::string store_path;
  std::string estop_path;
  std::string board_id = "virtual-due";
  double max_runtime_s = 0.0;  // 0: run until a signal
  bool watchdog_reset = false;
  int parent_pipe_fd = -1;  // -1: no parent watched
};

const char kUsage[] =
    "usage: virtual_due [--dac-udp PORT] [--time-scale K] [--store PATH] [--board-id ID]\n"
    "                   [--estop-file PATH] [--max-runtime-s S] [--watchdog-reset]\n"
    "                   [--parent-pipe FD]\n"
    "Runs the rig firmware core on a pseudo-terminal; prints 'pty <path>' once it is ready.\n"
    "  --dac-udp PORT     send 'latch <board_ms> <c0>..<c7>' to 127.0.0.1:PORT on every LDAC\n"
    "  --time-scale K     board clock runs K times real time (default 1)\n"
    "  --store PATH       the board's flash (256 KB file: stored trajectory, uploaded models);\n"
    "                     created erased when missing (default: in memory, kept for no reset)\n"
    "  --board-id ID      Info.board_id, at most 15 characters (default virtual-due)\n"
    "  --estop-file PATH  hardware e-stop input: active while PATH exists (default: none wired)\n"
    "  --max-runtime-s S  vent and exit 0 after S real seconds (default: never)\n"
    "  --watchdog-reset   boot as after a watchdog reset (latched FAULT_WATCHDOG)\n"
    "  --parent-pipe FD   the read end of a pipe whose write end only the parent holds: vent\n"
    "                     and exit 0 when it reads end of file (the parent died)\n";

bool parse_number(const char* text, double* value) {
  char* end = nullptr;
  *value = std::strtod(text, &end);
  return end != text && *end == '\0';
}

// Returns 0 on success, else the exit code (after printing why).
int parse(int argc, char** argv, Options* options) {
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--help" || flag == "-h") {
      std::fputs(kUsage, stdout);
      return -1;
    }
    if (flag == "--watchdog-reset") {
      options->watchdog_reset = true;
      continue;
    }
    const bool known = flag == "--dac-udp" || flag == "--time-scale" || flag == "--store" ||
                       flag == "--board-id" || flag == "--max-runtime-s" || flag == "--estop-file" ||
                       flag == "--parent-pipe";
    if (!known) {
      std::fprintf(stderr, "virtual_due: unknown option '%s'\n%s", flag.c_str(), kUsage);
      return 2;
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "virtual_due: %s needs a value\n%s", flag.c_str(), kUsage);
      return 2;
    }
    const char* value = argv[++i];
    double number = 0;
    if (flag == "--dac-udp") {
      if (!parse_number(value, &number) || number < 1 || number > 65535 ||
          number != static_cast<int>(number)) {
        std::fprintf(stderr, "virtual_due: --dac-udp: '%s' is not a UDP port 1..65535\n", value);
        return 2;
      }
      options->dac_udp_port = static_cast<int>(number);
    } else if (flag == "--time-scale") {
      if (!parse_number(value, &number) || !(number > 0) || number > 1e6) {
        std::fprintf(stderr, "virtual_due: --time-scale: '%s' is not a number in (0, 1e6]\n",
                     value);
        return 2;
      }
      options->time_scale = number;
    } else if (flag == "--store") {
      options->store_path = value;
    } else if (flag == "--estop-file") {
      options->estop_path = value;
    } else if (flag == "--board-id") {
      if (std::strlen(value) == 0 || std::strlen(value) > 15) {
        std::fprintf(stderr, "virtual_due: --board-id: '%s' must have 1..15 characters\n", value);
        return 2;
      }
      options->board_id = value;
    } else if (flag == "--max-runtime-s") {
      if (!parse_number(value, &number) || !(number > 0)) {
        std::fprintf(stderr, "virtual_due: --max-runtime-s: '%s' is not a positive number\n",
                     value);
        return 2;
      }
      options->max_runtime_s = number;
    } else if (flag == "--parent-pipe") {
      if (!parse_number(value, &number) || number < 0 || number > 65535 ||
          number != static_cast<int>(number) || ::fcntl(static_cast<int>(number), F_GETFD) < 0) {
        std::fprintf(stderr, "virtual_due: --parent-pipe: '%s' is not an open file descriptor\n",
                     value);
        return 2;
      }
      options->parent_pipe_fd = static_cast<int>(number);
    }
  }
  return 0;
}

// True once the parent is gone: its end of the pipe closed (end of file, or a hang-up). The
// pipe, not PR_SET_PDEATHSIG, because the kernel closes a dead process's descriptors whichever
// thread started us, while the death signal fires when that *thread* exits. Anything the parent
// writes is read and ignored.
bool parent_gone(int fd) {
  if (fd < 0) return false;
  pollfd watched{fd, POLLIN, 0};
  if (::poll(&watched, 1, 0) <= 0) return false;
  if (watched.revents & (POLLHUP | POLLERR | POLLNVAL)) return true;
  char ignored[64];
  const ssize_t got = ::read(fd, ignored, sizeof ignored);
  return got == 0 || (got < 0 && errno != EAGAIN && errno != EINTR);
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  const int parsed = parse(argc, argv, &options);
  if (parsed != 0) return parsed < 0 ? 0 : parsed;

  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);

  sim::PtyLink link;
  std::string error;
  if (!link.open(&error)) {
    std::fprintf(stderr, "virtual_due: %s\n", error.c_str());
    return 1;
  }
  sim::ScaledClock clock(options.time_scale);
  sim::UdpDacTap dac(clock, options.dac_udp_port);
  sim::SimWatchdog watchdog(options.watchdog_reset);
  static sim::FileFlash flash(options.store_path);  // static: 256 KB, like the Due's bank 1
  if (!flash.open(&error)) {
    std::fprintf(stderr, "virtual_due: %s\n", error.c_str());
    return 2;
  }
  sim::FileInput estop(options.estop_path);
  const rig::Ports ports{clock, link, dac, watchdog, flash, estop};

  rig::BoardConfig config;
  config.board_id = options.board_id.c_str();
  static rig::Board board(ports, rig::compiled_in_model(), config);  // static: like the Due, not on the stack
  board.begin();

  std::printf("pty %s\n", link.slave_path().c_str());
  std::fflush(stdout);

  const auto started = std::chrono::steady_clock::now();
  while (!stop_requested && !parent_gone(options.parent_pipe_fd)) {
    board.poll();
    if (options.max_runtime_s > 0) {
      const std::chrono::duration<double> ran = std::chrono::steady_clock::now() - started;
      if (ran.count() >= options.max_runtime_s) break;
    }
    // The Due's loop() spins; here a short sleep keeps the host machine idle. 200 us keeps
    // reply latency well under a millisecond of real time.
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  board.vent();
  board.poll();  // flush the vent's telemetry
  return 0;
}
