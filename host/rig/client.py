"""RigClient: the host end of the rig protocol over a serial port (the Due's native USB port or
the virtual Due's pseudo-terminal). Requests carry sequence numbers and wait for the matching
Response; telemetry and unsolicited frame errors arriving meanwhile are queued separately."""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Iterable, Sequence

import serial
from google.protobuf.message import DecodeError

from host.rig import rig_pb2
from host.rig.errors import RigError, RigFrameError, RigLinkError, RigTimeoutError
from host.rig.framing import MAX_PAYLOAD, FramingError, FrameDecoder, encode_frame

# Opening the Due's programming port at 1200 baud erases the flash; the client never does.
FORBIDDEN_BAUDRATE = 1200
DEFAULT_BAUDRATE = 115200
MAX_CHANNELS = 8          # rig.options: SetDigits.digits max_count
WAYPOINTS_PER_CHUNK = 16  # rig.options: LoadTrajectory.waypoints max_count
TELEMETRY_QUEUE_LENGTH = 4096
FRAME_ERRORS_KEPT = 256
UINT32_MAX = 2**32 - 1
_READ_SLICE_S = 0.02      # serial read timeout: how often a waiting call re-checks its deadline

_SHAPES = {
    "waypoints": rig_pb2.TRAJECTORY_WAYPOINTS,
    "line": rig_pb2.TRAJECTORY_LINE,
    "circle": rig_pb2.TRAJECTORY_CIRCLE,
    "lemniscate": rig_pb2.TRAJECTORY_LEMNISCATE,
}


def _finite(name: str, value: float) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return number


def _vec3(name: str, value: Sequence[float] | None) -> rig_pb2.Vec3 | None:
    if value is None:
        return None
    try:
        values = [float(v) for v in value]
    except (TypeError, ValueError):
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be three finite numbers (mm), got {value!r}")
    return rig_pb2.Vec3(x=values[0], y=values[1], z=values[2])


def _whole(name: str, value: int, limit: int) -> int:
    """value as an int in 0..limit; ValueError naming the field otherwise."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if value == int(value) and 0 <= value <= limit:
            return int(value)
    raise ValueError(f"{name} must be an integer 0-{limit}, got {value!r}")


def _digits(name: str, values: Iterable[int], limit: int) -> list[int]:
    digits = list(values)
    if len(digits) > MAX_CHANNELS:
        raise ValueError(f"{name}: at most {MAX_CHANNELS} channels, got {len(digits)}")
    return [_whole(f"{name}[{channel}] (digit)", v, limit) for channel, v in enumerate(digits)]


class RigClient:
    """Request/response client of one board.

    timeout is how long each request waits for its answer, in seconds. As a context manager
    the client vents every channel on exit, so no valve stays pressurised when the host goes.
    """

    def __init__(self, port_path: str, timeout: float = 1.0, baudrate: int = DEFAULT_BAUDRATE):
        if baudrate == FORBIDDEN_BAUDRATE:
            raise ValueError(
                "refusing to open the rig port at 1200 baud: on the Due that erases the flash"
            )
        if not timeout > 0:
            raise ValueError(f"timeout must be positive seconds, got {timeout!r}")
        self.port_path = port_path
        self.timeout = float(timeout)
        try:
            self._serial = serial.Serial(
                port_path, baudrate=baudrate, timeout=_READ_SLICE_S, write_timeout=timeout,
                exclusive=True,
            )
        except (serial.SerialException, OSError) as error:
            raise RigLinkError(f"cannot open rig port {port_path}: {error}") from error
        self._decoder = FrameDecoder()
        self._seq = 0
        self._responses: deque[rig_pb2.Response] = deque()
        self._telemetry: deque[rig_pb2.Telemetry] = deque()
        self.telemetry_dropped = 0  # telemetry discarded because nobody read the queue
        self.frame_errors: deque[rig_pb2.FrameError] = deque(maxlen=FRAME_ERRORS_KEPT)
        self.frame_error_count = 0  # unsolicited FrameErrors since the port was opened
        self.stale_responses = 0  # responses whose seq matched no waiting request
        self.received_payloads: deque[bytes] = deque(maxlen=64)  # last good frames, for debugging

    # ------------------------------------------------------------------ life cycle

    def close(self) -> None:
        self._serial.close()

    def __enter__(self) -> "RigClient":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.vent()
        except Exception as error:  # the board may already be gone; say so, never hide it
            if exc is None:
                self.close()
                raise RigLinkError(f"could not vent the board on close: {error}") from error
            exc.add_note(f"could not vent the board on close: {error}")
        self.close()

    # ------------------------------------------------------------------ typed requests

    def info(self) -> rig_pb2.Info:
        return self.request("get_info", rig_pb2.GetInfo()).info

    def set_digits(self, digits: Sequence[int]) -> rig_pb2.DigitsApplied:
        """Set every channel at once (channel 0 first); the board clamps to its limits."""
        message = rig_pb2.SetDigits(digits=_digits("digits", digits, 255))
        return self.request("set_digits", message).digits

    def set_target(self, x: float, y: float, z: float) -> rig_pb2.TargetSolved:
        """Tip target in mm; the board's model answers cluster, digits and clamped."""
        point = _vec3("target", (x, y, z))
        message = rig_pb2.SetTarget(x=point.x, y=point.y, z=point.z)
        return self.request("set_target", message).target

    def vent(self) -> rig_pb2.Response:
        return self.request("vent", rig_pb2.Vent())

    def estop(self) -> rig_pb2.Status:
        """Software emergency stop: the board vents and refuses outputs until clear_fault()."""
        return self.request("estop", rig_pb2.EStop()).status

    def clear_fault(self) -> rig_pb2.Response:
        return self.request("clear_fault", rig_pb2.ClearFault())

    def set_limits(
        self, max_digit: Sequence[int] = (), link_timeout_ms: int = 0
    ) -> rig_pb2.Response:
        """Per-channel maximum digits and the link-loss timeout (0 keeps the current one)."""
        message = rig_pb2.SetLimits(
            max_digit=_digits("max_digit", max_digit, 255),
            link_timeout_ms=_whole("link_timeout_ms", link_timeout_ms, UINT32_MAX),
        )
        return self.request("set_limits", message)

    def load_trajectory(
        self,
        shape: str | int,
        *,
        start: Sequence[float] | None = None,
        direction: Sequence[float] | None = None,
        centre: Sequence[float] | None = None,
        radius: float = 0.0,
        rotation_x_deg: float = 0.0,
        spacing: float = 0.0,
        waypoints: Sequence[Sequence[float]] = (),
        dwell_ms: int = 0,
        loops: int = 0,
        start_at_boot: bool = False,
        standalone: bool = False,
    ) -> rig_pb2.Response:
        """Load a line, circle, lemniscate (thesis eq. 4.3-4.5) or waypoint list on the board.

        Waypoint lists longer than one message holds are sent in chunks, the later ones with
        append set. Returns the answer to the last chunk.
        """
        if isinstance(shape, str):
            if shape not in _SHAPES:
                raise ValueError(f"shape must be one of {sorted(_SHAPES)}, got {shape!r}")
            shape = _SHAPES[shape]
        points = [_vec3(f"waypoints[{i}]", p) for i, p in enumerate(waypoints)]
        if shape == rig_pb2.TRAJECTORY_WAYPOINTS and not points:
            raise ValueError("a waypoint trajectory needs at least one waypoint")
        common = dict(
            shape=shape, start=_vec3("start", start), direction=_vec3("direction", direction),
            centre=_vec3("centre", centre), radius=_finite("radius", radius),
            rotation_x_deg=_finite("rotation_x_deg", rotation_x_deg),
            spacing=_finite("spacing", spacing), dwell_ms=_whole("dwell_ms", dwell_ms, UINT32_MAX),
            loops=_whole("loops", loops, UINT32_MAX), start_at_boot=bool(start_at_boot),
            standalone=bool(standalone),
        )
        chunks = [points[i : i + WAYPOINTS_PER_CHUNK] for i in range(0, len(points), WAYPOINTS_PER_CHUNK)]
        answer = None
        for index, chunk in enumerate(chunks or [[]]):
            message = rig_pb2.LoadTrajectory(waypoints=chunk, append=index > 0, **common)
            answer = self.request("load_trajectory", message)
        return answer

    def play(self) -> rig_pb2.Response:
        return self.request("play", rig_pb2.Play())

    def pause(self) -> rig_pb2.Response:
        return self.request("pause", rig_pb2.Pause())

    def stop(self) -> rig_pb2.Response:
        return self.request("stop", rig_pb2.Stop())

    def status(self) -> rig_pb2.Status:
        return self.request("get_status", rig_pb2.GetStatus()).status

    def heartbeat(self) -> rig_pb2.Response:
        return self.request("heartbeat", rig_pb2.Heartbeat())

    # ------------------------------------------------------------------ generic request

    def request(self, body_field: str, body) -> rig_pb2.Response:
        """Send Request{seq, body_field: body}; return the matching Response.

        Raises RigError when the board answers with an error code, RigFrameError when the
        board could not decode this request (FrameError carrying its seq), RigTimeoutError (or
        RigFrameError when the board reported an unattributed bad frame meanwhile) when no
        answer comes.
        """
        seq = self._next_seq()
        request = rig_pb2.Request(seq=seq)
        getattr(request, body_field).CopyFrom(body)
        payload = request.SerializeToString()
        if len(payload) > MAX_PAYLOAD:
            raise ValueError(
                f"{body_field} request is {len(payload)} bytes, over the {MAX_PAYLOAD}-byte limit"
            )
        return self.exchange(encode_frame(payload), seq, body_field)

    def exchange(self, wire: bytes, seq: int, what: str) -> rig_pb2.Response:
        """Write wire bytes verbatim and wait for the Response carrying seq (see request())."""
        frame_errors_before = self.frame_error_count
        self.stale_responses += len(self._responses)  # answers to requests that timed out
        self._responses.clear()
        self.send_raw(wire)
        deadline = time.monotonic() + self.timeout
        while True:
            while self._responses:
                response = self._responses.popleft()
                if response.seq != seq:
                    self.stale_responses += 1
                    continue
                if response.error != rig_pb2.OK:
                    raise RigError(what, response.error)
                return response
            for frame_error in self._frame_errors_since(frame_errors_before):
                if frame_error.seq == seq:  # the board read our seq, then failed to decode
                    raise RigFrameError(frame_error.error, frame_error.bad_frames, what)
            if time.monotonic() >= deadline:
                if self.frame_error_count > frame_errors_before:
                    last = self.frame_errors[-1]
                    raise RigFrameError(last.error, last.bad_frames)
                raise RigTimeoutError(
                    f"no answer to {what} (seq {seq}) from {self.port_path} "
                    f"within {self.timeout:g} s"
                )
            self._pump()

    def send_raw(self, data: bytes) -> None:
        """Write bytes to the link verbatim (tests use it to send bad frames)."""
        try:
            self._serial.write(data)
            self._serial.flush()
        except (serial.SerialException, OSError) as error:
            raise RigLinkError(f"cannot write to rig port {self.port_path}: {error}") from error

    # ------------------------------------------------------------------ telemetry

    def next_telemetry(self, timeout: float) -> rig_pb2.Telemetry:
        """Oldest queued telemetry, waiting up to timeout seconds for one to arrive."""
        deadline = time.monotonic() + timeout
        while not self._telemetry:
            if time.monotonic() >= deadline:
                raise RigTimeoutError(f"no telemetry from {self.port_path} within {timeout:g} s")
            self._pump()
        return self._telemetry.popleft()

    def drain_telemetry(self) -> list[rig_pb2.Telemetry]:
        """Everything queued so far (after reading what the port already holds)."""
        self._pump(block=False)
        items = list(self._telemetry)
        self._telemetry.clear()
        return items

    def wait_frame_error(self, timeout: float) -> rig_pb2.FrameError:
        """Wait for the next unsolicited FrameError from the board."""
        count = self.frame_error_count
        deadline = time.monotonic() + timeout
        while self.frame_error_count == count:
            if time.monotonic() >= deadline:
                raise RigTimeoutError(f"no frame error from {self.port_path} within {timeout:g} s")
            self._pump()
        return self._frame_errors_since(count)[0]

    # ------------------------------------------------------------------ internals

    def _frame_errors_since(self, count: int) -> list[rig_pb2.FrameError]:
        """The FrameErrors received after the first count (as far as they are still kept)."""
        newer = min(self.frame_error_count - count, len(self.frame_errors))
        return list(self.frame_errors)[len(self.frame_errors) - newer:]

    def _next_seq(self) -> int:
        self._seq = self._seq % 0xFFFFFFFF + 1  # 1 .. 2**32-1; 0 means "unknown"
        return self._seq

    def _pump(self, block: bool = True) -> None:
        """Read what the port has (waiting up to one read slice when block) and sort it."""
        try:
            waiting = self._serial.in_waiting
            data = self._serial.read(max(1, waiting)) if (block or waiting) else b""
        except (serial.SerialException, OSError) as error:
            raise RigLinkError(f"cannot read from rig port {self.port_path}: {error}") from error
        problems = []
        for item in self._decoder.feed(data):
            if isinstance(item, FramingError):
                problems.append(f"corrupt frame from the board: {item}")
                continue
            self.received_payloads.append(item)
            message = rig_pb2.BoardMessage()
            try:
                message.ParseFromString(item)
            except DecodeError as error:
                problems.append(f"board frame is not a rig.BoardMessage: {error}")
                continue
            kind = message.WhichOneof("kind")
            if kind == "response":
                self._responses.append(message.response)
            elif kind == "telemetry":
                if len(self._telemetry) == TELEMETRY_QUEUE_LENGTH:
                    self._telemetry.popleft()
                    self.telemetry_dropped += 1
                self._telemetry.append(message.telemetry)
            elif kind == "frame_error":
                self.frame_errors.append(message.frame_error)
                self.frame_error_count += 1
            else:
                problems.append("board message carries no response, telemetry or frame error")
        if problems:
            raise RigLinkError(f"{self.port_path}: " + "; ".join(problems))
