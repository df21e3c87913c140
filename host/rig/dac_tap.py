"""Listener for the virtual Due's DAC tap: one UDP datagram per DAC latch,
ASCII `latch <board_ms> <c0> <c1> <c2> <c3> <c4> <c5> <c6> <c7>\\n` (codes per DAC channel A..H)."""

from __future__ import annotations

import select
import socket
import threading
import time
from dataclasses import dataclass
from typing import Callable

from host.firmware_constants import DAC_OUTPUTS as DAC_CHANNELS


@dataclass(frozen=True)
class Latch:
    board_ms: int              # board clock when LDAC was pulsed
    codes: tuple[int, ...]     # 8-bit code per DAC channel A..H
    received_s: float          # host monotonic time of arrival


def parse_latch(datagram: bytes, received_s: float = 0.0) -> Latch:
    """Parse one tap datagram; ValueError names what is wrong."""
    try:
        text = datagram.decode("ascii")
    except UnicodeDecodeError as error:
        raise ValueError(f"DAC tap datagram is not ASCII: {datagram[:40]!r}") from error
    fields = text.split()
    if len(fields) != 2 + DAC_CHANNELS or fields[0] != "latch":
        raise ValueError(
            f"DAC tap datagram must be 'latch <board_ms> <c0>..<c7>', got {text.strip()!r}"
        )
    try:
        board_ms = int(fields[1])
        codes = tuple(int(f) for f in fields[2:])
    except ValueError as error:
        raise ValueError(f"DAC tap datagram has a non-integer field: {text.strip()!r}") from error
    if any(not 0 <= c <= 255 for c in codes):
        raise ValueError(f"DAC tap datagram has a code outside 0-255: {text.strip()!r}")
    return Latch(board_ms, codes, received_s)


class DacTap:
    """Records every latch sent to 127.0.0.1:port (port chosen by the OS; pass it to the
    virtual Due as --dac-udp). Malformed datagrams are kept in .errors, never dropped."""

    def __init__(self) -> None:
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.bind(("127.0.0.1", 0))
        self._socket.setblocking(False)
        self.port: int = self._socket.getsockname()[1]
        self._latches: list[Latch] = []
        self.errors: list[str] = []
        self._changed = threading.Condition()
        self._running = True
        self._thread = threading.Thread(target=self._receive, name="dac-tap", daemon=True)
        self._thread.start()

    def _drain(self) -> None:
        """Take every datagram already in the socket; called with the lock held, so latches keep
        the order they were sent in whoever reads them."""
        while True:
            try:
                datagram = self._socket.recv(512)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # closed
            try:
                self._latches.append(parse_latch(datagram, time.monotonic()))
            except ValueError as error:
                self.errors.append(str(error))

    def _receive(self) -> None:
        # Waiters are woken from here; readers also drain the socket themselves, because the
        # virtual Due sends a latch before it answers the request that caused it: a reader that
        # has the answer finds the latch in the socket even when this thread has not been
        # scheduled (a busy host held it off by ~50 ms, long enough to measure a stale plant).
        while self._running:
            try:
                readable, _, _ = select.select([self._socket], [], [], 0.05)
            except (OSError, ValueError):
                break
            if readable:
                with self._changed:
                    self._drain()
                    self._changed.notify_all()

    def latches(self, since: int = 0) -> list[Latch]:
        """The latches received so far, from index `since` on."""
        with self._changed:
            self._drain()
            return self._latches[since:]

    def latest(self) -> Latch | None:
        with self._changed:
            self._drain()
            return self._latches[-1] if self._latches else None

    def wait_for(self, predicate: Callable[[Latch], bool], timeout: float, after: int = 0) -> Latch:
        """First latch at index >= after satisfying predicate; TimeoutError when none in time."""
        deadline = time.monotonic() + timeout
        with self._changed:
            while True:
                self._drain()
                for latch in self._latches[after:]:
                    if predicate(latch):
                        return latch
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(
                        f"no matching DAC latch within {timeout:g} s "
                        f"({len(self._latches) - after} latch(es) seen)"
                    )
                self._changed.wait(remaining)

    def close(self) -> None:
        self._running = False
        self._thread.join()
        self._socket.close()

    def __enter__(self) -> "DacTap":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
