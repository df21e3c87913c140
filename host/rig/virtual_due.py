"""Launch the virtual Due (firmware/sim/, built into build/firmware/sim/virtual_due) and hand
back the pseudo-terminal it speaks the rig protocol on."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_BINARY = REPO_ROOT / "build" / "firmware" / "sim" / "virtual_due"
# Where CMake puts the target when the sim directory is not a subproject.
FALLBACK_BINARY = REPO_ROOT / "build" / "firmware" / "virtual_due"
BINARY_ENV = "RIG_VIRTUAL_DUE"
BUILD_COMMAND = (
    "make firmware (or, after scripts/setup: "
    "cmake -S firmware -B build/firmware -G Ninja && cmake --build build/firmware -j2)"
)
_OUTPUT_LINES_KEPT = 200


class VirtualDueNotBuilt(FileNotFoundError):
    """The virtual Due executable does not exist."""


class VirtualDueError(RuntimeError):
    """The virtual Due did not start or misbehaved."""


def find_binary() -> Path:
    """$RIG_VIRTUAL_DUE, else build/firmware/sim/virtual_due (or build/firmware/virtual_due)."""
    configured = os.environ.get(BINARY_ENV)
    candidates = [Path(configured)] if configured else [DEFAULT_BINARY, FALLBACK_BINARY]
    for path in candidates:
        if path.is_file() and os.access(path, os.X_OK):
            return path
    source = f"${BINARY_ENV}" if configured else "the default build locations"
    raise VirtualDueNotBuilt(
        f"virtual Due not built: {' nor '.join(map(str, candidates))} ({source}) is missing or "
        f"not executable; build it from {REPO_ROOT} with: {BUILD_COMMAND}"
    )


class VirtualDue:
    """One virtual Due process. Use as a context manager, or start() / stop().

    time_scale runs the board clock that many times faster than real time; store is its flash
    file (models, boot trajectory; locked while it runs); dac_udp_port receives the DAC tap.
    The process never outlives this one: it holds the read end of a pipe whose write end only
    this process has (--parent-pipe), and vents and exits at its end of file, which the kernel
    delivers however this process ends (kill -9 included). max_runtime_s is a second bound.
    """

    def __init__(
        self,
        *,
        binary: str | Path | None = None,
        dac_udp_port: int | None = None,
        time_scale: float = 1.0,
        store: str | Path | None = None,
        board_id: str | None = None,
        max_runtime_s: float = 120.0,
        extra_args: tuple[str, ...] = (),
        start_timeout_s: float = 10.0,
    ) -> None:
        self.binary = Path(binary) if binary else find_binary()
        args = [str(self.binary), "--time-scale", f"{time_scale:g}",
                "--max-runtime-s", f"{max_runtime_s:g}"]
        if dac_udp_port is not None:
            args += ["--dac-udp", str(int(dac_udp_port))]
        if store is not None:
            args += ["--store", str(store)]
        if board_id is not None:
            args += ["--board-id", board_id]
        self.args = args + list(extra_args)
        self.start_timeout_s = start_timeout_s
        self.pty_path: str | None = None
        self.output: list[str] = []  # the process's stdout/stderr lines (last few kept)
        self._process: subprocess.Popen | None = None
        self._readers: list[threading.Thread] = []
        self._pty_found = threading.Event()
        self._parent_end: int | None = None  # the pipe's write end (see the class doc)

    def start(self) -> str:
        """Start the process and return its pty path once it has printed `pty <path>`."""
        child_end, parent_end = os.pipe()  # both close on exec: the child's is passed on explicitly
        try:
            self._process = subprocess.Popen(
                self.args + ["--parent-pipe", str(child_end)], stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1,
                pass_fds=(child_end,),
                start_new_session=True,  # its own process group: stop() reaches any child too
            )
        except BaseException:
            os.close(parent_end)
            raise
        finally:
            os.close(child_end)
        self._parent_end = parent_end
        for stream, name in ((self._process.stdout, "stdout"), (self._process.stderr, "stderr")):
            reader = threading.Thread(target=self._read_output, args=(stream, name), daemon=True)
            reader.start()
            self._readers.append(reader)
        deadline = time.monotonic() + self.start_timeout_s
        while not self._pty_found.wait(0.05):
            if self._process.poll() is not None or time.monotonic() >= deadline:
                exited = self._process.poll()
                self.stop()  # also waits for the output readers: every line it printed is in
                reason = (f"exited with code {exited}" if exited is not None
                          else f"printed no 'pty <path>' line within {self.start_timeout_s:g} s")
                said = [line.split(": ", 1)[1] for line in self.output
                        if line.startswith("stderr: ") and line.split(": ", 1)[1].strip()]
                # Its own words first (the one line a command shows), then how it was run.
                raise VirtualDueError(
                    (f"{said[0]} ({reason})" if said else f"the virtual Due {reason}")
                    + f"\ncommand: {' '.join(self.args)}\noutput:\n" + "\n".join(self.output[-20:])
                )
        return self.pty_path

    def _read_output(self, stream, name: str) -> None:
        # Drained continuously so a chatty process never blocks on a full pipe.
        for line in stream:
            line = line.rstrip("\n")
            if name == "stdout" and self.pty_path is None and line.startswith("pty "):
                self.pty_path = line[4:].strip()
                self._pty_found.set()
            self.output.append(f"{name}: {line}")
            del self.output[:-_OUTPUT_LINES_KEPT]

    @property
    def returncode(self) -> int | None:
        return None if self._process is None else self._process.poll()

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """SIGTERM (the board vents and exits), SIGKILL if it does not go in time."""
        if self._process is None:
            return None
        if self._process.poll() is None:
            self._signal_group(signal.SIGTERM)
            try:
                self._process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self._signal_group(signal.SIGKILL)
                self._process.wait()
        for reader in self._readers:
            reader.join(1.0)
        if self._parent_end is not None:
            os.close(self._parent_end)
            self._parent_end = None
        return self._process.returncode

    def _signal_group(self, signum: int) -> None:
        try:
            os.killpg(self._process.pid, signum)
        except ProcessLookupError:  # exited meanwhile
            pass

    def __enter__(self) -> "VirtualDue":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
