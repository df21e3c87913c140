"""RigClient: the host end of the rig protocol over a serial port (the Due's native USB port or
the virtual Due's pseudo-terminal).

One reader thread owns the port's input: it sorts every board message into the answer a waiting
request expects (matched on seq and on the body type), the telemetry queue or the frame-error
history. Requests may therefore come from several threads at once, and an optional heartbeat
thread keeps a hosted session's link alive while the caller waits (for telemetry, say).
"""

from __future__ import annotations

import errno
import math
import numbers
import secrets
import threading
import time
import zlib
from collections import deque
from typing import Callable, Iterable, Sequence

import serial
from google.protobuf.message import DecodeError

from host.firmware_constants import FLASH_PAGE_SIZE, MAX_CHANNELS, MODEL_ID_SIZE, STORED_NAME_SIZE
from host.firmware_constants import PROTOCOL_VERSION  # revision 2 added the link-timeout lease
from host.rig import rig_pb2
from host.rig.errors import RigError, RigFrameError, RigLinkError, RigPortBusy, RigTimeoutError
from host.rig.framing import DELIMITER, MAX_PAYLOAD, FramingError, FrameDecoder, encode_frame

# Opening the Due's programming port at 1200 baud erases the flash; the client never does.
FORBIDDEN_BAUDRATE = 1200
DEFAULT_BAUDRATE = 115200
WAYPOINTS_PER_CHUNK = 16  # rig.options: LoadTrajectory.waypoints max_count
DIGIT_POINTS_PER_CHUNK = 12  # rig.options: LoadDigitPoints.points max_count
# The firmware asserts that rig.options' bounds are its MAX_CHANNELS digits per list, names of
# STORED_NAME_SIZE bytes with their NUL and model chunks of one flash page.
STORED_NAME_MAX = STORED_NAME_SIZE - 1
MODEL_CHUNK = FLASH_PAGE_SIZE
TELEMETRY_QUEUE_LENGTH = 4096
FRAME_ERRORS_KEPT = 256
LINK_PROBLEMS_KEPT = 16
UINT32_MAX = 2**32 - 1
SEQ_MAX = UINT32_MAX      # seq runs 1 .. 2**32-1 and wraps to 1; 0 means "unknown"
_READ_SLICE_S = 0.2       # serial read timeout: how soon the reader notices close() at worst

# The Response body the board's OK answer to each request carries (proto/README.md, "Requests
# and answers"); None: no body. An answer with the right seq but another body is not the one
# awaited (a late answer to an earlier writer's request) and is discarded. A typed call is one
# row here and one small method below.
ANSWER_BODY = {
    "get_info": "info",
    "get_status": "status",
    "heartbeat": None,
    "set_digits": "digits",
    "set_target": "target",
    "vent": "digits",
    "estop": "status",
    "clear_fault": "status",
    "set_limits": "info",
    "load_trajectory": "status",
    "play": "status",
    "pause": "status",
    "stop": "status",
    "clear_boot_trajectory": "status",
    "load_digit_points": "status",
    "store_trajectory": "info",
    "play_stored": "status",
    "model_begin": "upload",
    "model_chunk": "upload",
    "model_commit": "info",
    "model_revert": "info",
}

# Requests sent again (under a new seq) when no answer comes: doing one of them twice is the
# same as doing it once. Anything that moves a valve or starts playback is never repeated: its
# answer may have been lost after the board acted on it.
IDEMPOTENT = frozenset({"get_info", "get_status", "heartbeat", "vent", "estop"})
DEFAULT_RETRIES = 2

# The heartbeat runs every HEARTBEAT_FRACTION of the board's link timeout (in real time), so
# three heartbeats in a row may go missing before the board vents; never more often than every
# HEARTBEAT_FLOOR_S, and a link timeout under HEARTBEAT_MIN_TIMEOUT_FLOORS floors is refused.
HEARTBEAT_FRACTION = 0.25
HEARTBEAT_FLOOR_S = 0.01
HEARTBEAT_MIN_TIMEOUT_FLOORS = 3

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
    """value (an int, a whole float, or a numpy number) as an int in 0..limit; ValueError naming
    the field otherwise."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        if math.isfinite(value) and value == int(value) and 0 <= value <= limit:
            return int(value)
    raise ValueError(f"{name} must be an integer 0-{limit}, got {value!r}")


def _digits(name: str, values: Iterable[int], limit: int) -> list[int]:
    digits = list(values)
    if len(digits) > MAX_CHANNELS:
        raise ValueError(f"{name}: at most {MAX_CHANNELS} channels, got {len(digits)}")
    return [_whole(f"{name}[{channel}] (digit)", v, limit) for channel, v in enumerate(digits)]


def board_label(name: str) -> str:
    """The stored trajectory's name as the board keeps it: printable ASCII, at most
    STORED_NAME_MAX characters (every other character becomes '_')."""
    return "".join(c if " " <= c <= "~" else "_" for c in str(name))[:STORED_NAME_MAX]


def _learning(learned) -> rig_pb2.Learning:
    """rig.Learning from a mapping with model_id (16 bytes or 32 hex digits, or empty),
    passes, kept_pass, error_mean_mm, error_max_mm; ValueError naming the field."""
    model_id = learned.get("model_id") or b""
    if isinstance(model_id, str):
        try:
            model_id = bytes.fromhex(model_id)
        except ValueError:
            raise ValueError(f"learned model_id must be 32 hex digits, got {model_id!r}") from None
    if len(model_id) not in (0, MODEL_ID_SIZE):
        raise ValueError(f"learned model_id must be {MODEL_ID_SIZE} bytes, got {len(model_id)}")
    passes = _whole("learned passes", learned.get("passes", 0), UINT32_MAX)
    kept = _whole("learned kept_pass", learned.get("kept_pass", 0), max(passes, 0))
    if passes and kept < 1:
        raise ValueError(f"learned kept_pass must be 1-{passes}, got {kept}")
    mean = _finite("learned error_mean_mm", learned.get("error_mean_mm", 0.0))
    largest = _finite("learned error_max_mm", learned.get("error_max_mm", 0.0))
    if not 0 <= mean <= largest:
        raise ValueError(f"learned errors must be 0 <= mean <= max mm, got {mean!r} and {largest!r}")
    return rig_pb2.Learning(model_id=bytes(model_id), passes=passes, kept_pass=kept,
                            error_mean_mm=mean, error_max_mm=largest)


def heartbeat_period_s(link_timeout_ms: int, time_scale: float = 1.0) -> float:
    """Real seconds between heartbeats for a board link timeout in board ms, on a board whose
    clock runs time_scale times real time (1 for the Due, --time-scale K for a virtual Due)."""
    if not time_scale > 0 or not math.isfinite(time_scale):
        raise ValueError(f"time_scale must be a positive number, got {time_scale!r}")
    if not link_timeout_ms > 0:
        raise ValueError(f"link timeout must be positive ms, got {link_timeout_ms!r}")
    return max(HEARTBEAT_FLOOR_S, HEARTBEAT_FRACTION * link_timeout_ms / 1000.0 / time_scale)


class _Waiter:
    """One request call waiting for its answer: every seq it was sent under, the body it expects."""

    __slots__ = ("expected", "response", "frame_error", "wrong_bodies")

    def __init__(self, expected: str | None) -> None:
        self.expected = expected
        self.response: rig_pb2.Response | None = None
        self.frame_error: rig_pb2.FrameError | None = None
        self.wrong_bodies: list[str] = []  # OK answers under our seq with another body


class RigClient:
    """Request/response client of one board, safe to use from several threads.

    timeout is how long each request waits for its answer, in seconds; idempotent requests
    (IDEMPOTENT) are sent up to 1 + retries times before RigTimeoutError. time_scale is how
    much faster than real time the board's clock runs (1 for the Due; K for a virtual Due
    started with --time-scale K): the heartbeat period follows it. heartbeat=True starts the
    heartbeat at once (see start_heartbeat).

    As a context manager the client stops the heartbeat and vents every channel on exit, so
    no valve stays pressurised when the host goes.

    control=True serves the port's control socket (host.rig.control) while the client is open,
    so that `host estop`, `host vent` and `host status` work from another process although
    this one holds the port; `control_error` says why it could not be served (None: served).
    """

    def __init__(
        self,
        port_path: str,
        timeout: float = 1.0,
        baudrate: int = DEFAULT_BAUDRATE,
        *,
        retries: int = DEFAULT_RETRIES,
        time_scale: float = 1.0,
        heartbeat: bool = False,
        control: bool = True,
    ):
        if baudrate == FORBIDDEN_BAUDRATE:
            raise ValueError(
                "refusing to open the rig port at 1200 baud: on the Due that erases the flash"
            )
        if not timeout > 0:
            raise ValueError(f"timeout must be positive seconds, got {timeout!r}")
        self.retries = _whole("retries", retries, 100)
        heartbeat_period_s(1, time_scale)  # validates time_scale before the port opens
        self.port_path = port_path
        self.timeout = float(timeout)
        self.time_scale = float(time_scale)
        try:
            self._serial = serial.Serial(
                port_path, baudrate=baudrate, timeout=_READ_SLICE_S, write_timeout=timeout,
                exclusive=True,
            )
        except (serial.SerialException, OSError) as error:
            if getattr(error, "errno", None) in (errno.EAGAIN, errno.EWOULDBLOCK):
                raise RigPortBusy(f"cannot open rig port {port_path}: another process holds it "
                                  f"({error})", port_path) from error
            raise RigLinkError(f"cannot open rig port {port_path}: {error}") from error

        # Everything below is shared between the caller's threads, the reader and the
        # heartbeat; _state guards it and is notified whenever the reader sorted a message.
        self._state = threading.Condition()
        self._write_lock = threading.Lock()  # one frame on the wire at a time, never interleaved
        self._decoder = FrameDecoder()
        self._seq = secrets.randbelow(SEQ_MAX)  # the first request gets a random seq 1..SEQ_MAX
        self._waiters: dict[int, _Waiter] = {}
        self._telemetry: deque[rig_pb2.Telemetry] = deque()
        self.telemetry_dropped = 0  # telemetry discarded because nobody read the queue
        self.frame_errors: deque[rig_pb2.FrameError] = deque(maxlen=FRAME_ERRORS_KEPT)
        self.frame_error_count = 0  # FrameErrors since the port was opened
        self._frame_errors_handed = 0  # how many of them wait_frame_error() returned
        # Answers that matched no waiting request: another seq (a late answer to a request that
        # timed out, or to an earlier client's request) or the right seq with another body.
        self.discarded_responses = 0
        self.retried_requests = 0  # idempotent requests sent again after no answer
        self.corrupt_frames = 0  # board frames that failed COBS/CRC or were no BoardMessage
        self.link_problems: deque[str] = deque(maxlen=LINK_PROBLEMS_KEPT)
        self.received_payloads: deque[bytes] = deque(maxlen=64)  # last good frames, for debugging
        self._link_failure: RigLinkError | None = None  # the port failed; every call raises it
        self._last_request_s = time.monotonic()

        self._heartbeat_changed = threading.Condition()
        self._heartbeat_thread: threading.Thread | None = None
        self._heartbeat_stop = threading.Event()
        self._heartbeat_fixed_s: float | None = None  # a period the caller gave, else automatic
        self._heartbeat_period_s: float | None = None
        self._link_timeout_ms: int | None = None  # from the last Info the board sent
        self.heartbeats_sent = 0
        self.heartbeat_failures = 0
        self.heartbeat_error: Exception | None = None  # the last failure, kept for the caller

        # What the board received before this port was opened may end in half a frame, and what
        # it sent meanwhile is not ours: drop the input, then the protocol's flush (a lone 0x00
        # ends any partial frame; an empty frame is ignored).
        try:
            self._serial.reset_input_buffer()
        except (serial.SerialException, OSError) as error:
            self._serial.close()
            raise RigLinkError(f"cannot reset rig port {port_path}: {error}") from error
        self._closing = threading.Event()
        self._reader = threading.Thread(
            target=self._read_loop, name=f"rig-reader {port_path}", daemon=True)
        try:
            self._write(bytes((DELIMITER,)))
        except RigLinkError:
            self._serial.close()
            raise
        self._reader.start()
        self.control = None
        self.control_error: str | None = None
        if control:
            from host.rig.control import ControlError, ControlServer
            try:
                self.control = ControlServer(self, port_path)
            except (OSError, ControlError) as error:  # the board still works; say why not served
                self.control_error = str(error)
        if heartbeat:
            try:
                self.start_heartbeat()
            except Exception:
                self.close()
                raise

    # ------------------------------------------------------------------ life cycle

    def close(self) -> None:
        """Stop the heartbeat, the control socket and the reader and close the port (no vent:
        see __exit__)."""
        if self.control is not None:
            self.control.close()
        self.stop_heartbeat()
        self._closing.set()
        if self._reader.is_alive() and self._reader is not threading.current_thread():
            self._serial.cancel_read()  # wakes the reader out of its read at once
            self._reader.join()
        self._serial.close()

    def __enter__(self) -> "RigClient":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.stop_heartbeat()
        try:
            self.vent()
        except Exception as error:  # the board may already be gone; say so, never hide it
            if exc is None:
                self.close()
                raise RigLinkError(f"could not vent the board on close: {error}") from error
            exc.add_note(f"could not vent the board on close: {error}")
        self.close()

    # ------------------------------------------------------------------ typed requests

    def _call(self, body_field: str, message):
        """Send one request and return the typed body its answer carries (None for no body)."""
        response = self.request(body_field, message)
        expected = ANSWER_BODY[body_field]
        return None if expected is None else getattr(response, expected)

    def info(self) -> rig_pb2.Info:
        return self._call("get_info", rig_pb2.GetInfo())

    def status(self) -> rig_pb2.Status:
        return self._call("get_status", rig_pb2.GetStatus())

    def heartbeat(self) -> None:
        """Keep the link alive without changing anything (the answer has no body)."""
        return self._call("heartbeat", rig_pb2.Heartbeat())

    def set_digits(self, digits: Sequence[int]) -> rig_pb2.DigitsApplied:
        """Set every channel at once (channel 0 first); the board clamps to its limits."""
        return self._call("set_digits", rig_pb2.SetDigits(digits=_digits("digits", digits, 255)))

    def set_target(self, x: float, y: float, z: float) -> rig_pb2.TargetSolved:
        """Tip target in mm; the board's model answers cluster, digits and clamped."""
        point = _vec3("target", (x, y, z))
        return self._call("set_target", rig_pb2.SetTarget(x=point.x, y=point.y, z=point.z))

    def vent(self) -> rig_pb2.DigitsApplied:
        """Stop any playback and set every channel to 0; answers the digits (all 0)."""
        return self._call("vent", rig_pb2.Vent())

    def estop(self) -> rig_pb2.Status:
        """Software emergency stop: the board vents and refuses outputs until clear_fault()."""
        return self._call("estop", rig_pb2.EStop())

    def clear_fault(self) -> rig_pb2.Status:
        """Leave the latched fault state; the outputs stay at 0."""
        return self._call("clear_fault", rig_pb2.ClearFault())

    def set_limits(self, max_digit: Sequence[int] = (), link_timeout_ms: int = 0) -> rig_pb2.Info:
        """Per-channel maximum digits and the link-loss timeout in board ms (0 keeps the
        current one); answers the board's Info with the new limits."""
        message = rig_pb2.SetLimits(
            max_digit=_digits("max_digit", max_digit, 255),
            link_timeout_ms=_whole("link_timeout_ms", link_timeout_ms, UINT32_MAX),
        )
        return self._call("set_limits", message)

    def lease_link_timeout(self, link_timeout_ms: int) -> rig_pb2.Info:
        """Put link_timeout_ms (board ms) in force until the board ends the lease by itself (first
        link loss, end of a standalone playback, reset) or end_link_timeout_lease(); the
        configured timeout stays and returns then (proto/README.md, "The link-timeout lease").
        RigError (ERR_UNSUPPORTED) on a board that does not take leases (protocol 1)."""
        ms = _whole("link_timeout_lease_ms", link_timeout_ms, UINT32_MAX)
        if ms == 0:
            raise ValueError("a link-timeout lease must be positive board ms")
        info = self._call("set_limits", rig_pb2.SetLimits(link_timeout_lease_ms=ms))
        if not info.link_timeout_leased:  # a protocol-1 board skips the unknown field
            error = RigError("set_limits", rig_pb2.ERR_UNSUPPORTED)
            error.add_note(f"the board speaks protocol {info.protocol_version}; a link-timeout "
                           f"lease needs protocol {PROTOCOL_VERSION} (update its firmware)")
            raise error
        return info

    def end_link_timeout_lease(self) -> rig_pb2.Info:
        """Back to the configured link timeout now (no lease in force: nothing changes)."""
        return self._call("set_limits", rig_pb2.SetLimits(end_link_timeout_lease=True))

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
        rest_ms: int = 0,
        start_at_boot: bool = False,
        standalone: bool = False,
    ) -> rig_pb2.Status:
        """Load a line, circle, lemniscate (thesis eq. 4.3-4.5) or waypoint list on the board.

        Waypoint lists longer than one message holds are sent in chunks, the later ones with
        append set. rest_ms: a vented rest before point 0 of every loop (board ms). Returns the
        Status answering the last chunk (point_count: the whole list).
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
            loops=_whole("loops", loops, UINT32_MAX), rest_ms=_whole("rest_ms", rest_ms, UINT32_MAX),
            start_at_boot=bool(start_at_boot),
            standalone=bool(standalone),
        )
        chunks = [points[i : i + WAYPOINTS_PER_CHUNK] for i in range(0, len(points), WAYPOINTS_PER_CHUNK)]
        status = None
        for index, chunk in enumerate(chunks or [[]]):
            message = rig_pb2.LoadTrajectory(waypoints=chunk, append=index > 0, **common)
            status = self._call("load_trajectory", message)
        return status

    def load_digit_trajectory(
        self,
        targets: Sequence[Sequence[float]],
        digits: Sequence[Sequence[int]],
        *,
        dwell_ms: int = 0,
        loops: int = 0,
        rest_ms: int = 0,
        standalone: bool = False,
    ) -> rig_pb2.Status:
        """Load a digit trajectory: per point the target (mm, for reports) and the whole-digit
        command the board plays as it is (no model). Sent in chunks of DIGIT_POINTS_PER_CHUNK,
        every chunk after the first with append; each carries dwell, loops, rest and standalone.
        Digits above the board's limits load, and are clamped (and flagged) when played."""
        points = [_vec3(f"targets[{i}]", p) for i, p in enumerate(targets)]
        commands = [_digits(f"digits[{i}]", row, 255) for i, row in enumerate(digits)]
        if not points:
            raise ValueError("a digit trajectory needs at least one point")
        if len(commands) != len(points):
            raise ValueError(f"{len(points)} targets but {len(commands)} digit rows")
        settings = dict(dwell_ms=_whole("dwell_ms", dwell_ms, UINT32_MAX),
                        loops=_whole("loops", loops, UINT32_MAX),
                        rest_ms=_whole("rest_ms", rest_ms, UINT32_MAX), standalone=bool(standalone))
        status = None
        for first in range(0, len(points), DIGIT_POINTS_PER_CHUNK):
            chunk = [rig_pb2.DigitPoint(target=point, digits=bytes(row)) for point, row in
                     zip(points[first:first + DIGIT_POINTS_PER_CHUNK],
                         commands[first:first + DIGIT_POINTS_PER_CHUNK])]
            status = self._call("load_digit_points", rig_pb2.LoadDigitPoints(
                points=chunk, append=first > 0, **settings))
        return status

    def store_trajectory(self, *, boot: bool = False, replace: bool = False, name: str = "",
                         learned=None) -> rig_pb2.Info:
        """Store the loaded trajectory (either kind, with its dwell, loops and rest) in the
        board's flash; boot: also play it standalone after every reset. A stored digit (learned)
        trajectory is replaced only with replace (else RigError ERR_STORE_OCCUPIED). name is
        kept as board_label(name). learned: a mapping of what the learning recorded (model_id,
        passes, kept_pass, error_mean_mm, error_max_mm). Returns Info with the stored view."""
        message = rig_pb2.StoreTrajectory(boot=bool(boot), replace=bool(replace),
                                          name=board_label(name))
        if learned is not None:
            message.learned.CopyFrom(_learning(learned))
        return self._call("store_trajectory", message)

    def stored_trajectory(self) -> rig_pb2.StoredTrajectory | None:
        """What the board stores (Info.boot_trajectory), or None when nothing is stored."""
        stored = self.info().boot_trajectory
        return stored if stored.stored else None

    def play_stored(self) -> rig_pb2.Status:
        """Load the stored trajectory and play it standalone from point 0 (its rest first,
        vented). Refused while a playback runs (RigError ERR_BUSY: stop first) and with nothing
        stored (ERR_NO_TRAJECTORY)."""
        return self._call("play_stored", rig_pb2.PlayStored())

    def play(self) -> rig_pb2.Status:
        return self._call("play", rig_pb2.Play())

    def pause(self) -> rig_pb2.Status:
        return self._call("pause", rig_pb2.Pause())

    def stop(self) -> rig_pb2.Status:
        """Stop playback and vent."""
        return self._call("stop", rig_pb2.Stop())

    def clear_boot_trajectory(self) -> rig_pb2.Status:
        """Remove the trajectory the board's store plays after every reset."""
        return self._call("clear_boot_trajectory", rig_pb2.ClearBootTrajectory())

    def upload_model(self, image: bytes, model_id: bytes, persist: bool = False,
                     progress: Callable[[int, int], None] | None = None) -> rig_pb2.Info:
        """Upload a model image (host export-model's bytes) and make the board run it.

        Chunks of MODEL_CHUNK bytes in order, each with its CRC-32, then the commit, which the
        board answers only after checking the whole image; any refusal (RigError, with the
        model check it failed) or a lost link leaves the board on its previous model.
        `progress(sent, total)` is called after every chunk. Returns the board's Info.
        """
        image = bytes(image)
        model_id = bytes(model_id)
        if len(model_id) != MODEL_ID_SIZE:
            raise ValueError(f"model_id must be {MODEL_ID_SIZE} bytes, got {len(model_id)}")
        self._call("model_begin", rig_pb2.ModelBegin(
            length=len(image), crc32=zlib.crc32(image), model_id=model_id, persist=bool(persist)))
        for offset in range(0, len(image), MODEL_CHUNK):
            data = image[offset:offset + MODEL_CHUNK]
            self._call("model_chunk", rig_pb2.ModelChunk(offset=offset, data=data,
                                                         crc32=zlib.crc32(data)))
            if progress is not None:
                progress(offset + len(data), len(image))
        return self._call("model_commit", rig_pb2.ModelCommit())

    def revert_model(self) -> rig_pb2.Info:
        """Back to the compiled-in model; a persisted upload is forgotten."""
        return self._call("model_revert", rig_pb2.ModelRevert())

    # ------------------------------------------------------------------ generic request

    def request(self, body_field: str, body) -> rig_pb2.Response:
        """Send Request{seq, body_field: body}; return the Response answering it.

        The answer must carry this request's seq and, when OK, the body ANSWER_BODY names.
        Idempotent requests that get no answer in time are sent again under a new seq, up to
        retries times; an answer to any of those seqs is taken. Raises RigError when the board
        answers with an error code, RigFrameError when the board could not decode this request
        (FrameError carrying its seq), RigTimeoutError (or RigFrameError when the board reported
        an unattributed bad frame meanwhile) when no answer comes.
        """
        expected = self._expected_body(body_field)
        attempts = 1 + (self.retries if body_field in IDEMPOTENT else 0)
        seqs: list[int] = []
        for attempt in range(1, attempts + 1):
            seq = self._next_seq()
            seqs.append(seq)
            request = rig_pb2.Request(seq=seq)
            getattr(request, body_field).CopyFrom(body)
            payload = request.SerializeToString()
            if len(payload) > MAX_PAYLOAD:
                raise ValueError(f"{body_field} request is {len(payload)} bytes, over the "
                                 f"{MAX_PAYLOAD}-byte limit")
            try:
                return self._exchange(encode_frame(payload), seqs, body_field, expected,
                                      f"try {attempt} of {attempts}" if attempts > 1 else "")
            except (RigTimeoutError, RigFrameError) as error:
                unanswered = isinstance(error, RigTimeoutError) or error.request is None
                if attempt == attempts or not unanswered:
                    raise
                with self._state:
                    self.retried_requests += 1

    def exchange(self, wire: bytes, seq: int, what: str) -> rig_pb2.Response:
        """Write wire bytes verbatim (a frame of a `what` request under seq) and wait for the
        Response answering it (see request(); never retried)."""
        return self._exchange(wire, [seq], what, self._expected_body(what), "")

    def send_raw(self, data: bytes) -> None:
        """Write bytes to the link verbatim (tests use it to send bad frames)."""
        self._write(data)

    # ------------------------------------------------------------------ heartbeat

    def start_heartbeat(self, period_s: float | None = None) -> float:
        """Send a heartbeat whenever no request went out for one period, from a thread of its
        own, until stop_heartbeat() or close(). Returns the period in real seconds.

        Without period_s the period follows the board: HEARTBEAT_FRACTION of Info's
        link_timeout_ms divided by time_scale, at least HEARTBEAT_FLOOR_S, recomputed whenever
        an Info arrives (info(), set_limits()). A heartbeat that fails is counted
        (heartbeat_failures, heartbeat_error) and tried again one period later.
        """
        if period_s is not None and not (period_s > 0 and math.isfinite(period_s)):
            raise ValueError(f"heartbeat period must be positive seconds, got {period_s!r}")
        if period_s is None and self._link_timeout_ms is None:
            self.info()  # the board's link timeout; noted by _note_info
        with self._heartbeat_changed:
            self._heartbeat_fixed_s = period_s
            if period_s is None:
                real_timeout_s = self._link_timeout_ms / 1000.0 / self.time_scale
                if real_timeout_s < HEARTBEAT_MIN_TIMEOUT_FLOORS * HEARTBEAT_FLOOR_S:
                    raise ValueError(
                        f"the board's link timeout of {self._link_timeout_ms} ms at time scale "
                        f"{self.time_scale:g} is {real_timeout_s * 1e3:.3g} ms of real time, too "
                        f"short for a host heartbeat (at most one every "
                        f"{HEARTBEAT_FLOOR_S * 1e3:g} ms): raise it with set_limits or play "
                        "standalone")
            self._heartbeat_period_s = self._current_heartbeat_period()
            self._heartbeat_changed.notify_all()
            if self._heartbeat_thread is None:
                self._heartbeat_stop.clear()
                self._heartbeat_thread = threading.Thread(
                    target=self._heartbeat_loop, name=f"rig-heartbeat {self.port_path}",
                    daemon=True)
                self._heartbeat_thread.start()
            return self._heartbeat_period_s

    def stop_heartbeat(self) -> None:
        """Stop the heartbeat thread (waits for a heartbeat under way); no-op when not running."""
        with self._heartbeat_changed:
            thread = self._heartbeat_thread
            self._heartbeat_thread = None
            self._heartbeat_stop.set()
            self._heartbeat_changed.notify_all()
        if thread is not None and thread is not threading.current_thread():
            thread.join()

    @property
    def heartbeat_running(self) -> bool:
        return self._heartbeat_thread is not None

    @property
    def heartbeat_period(self) -> float | None:
        """Real seconds between heartbeats while the heartbeat runs, else None."""
        return self._heartbeat_period_s if self.heartbeat_running else None

    def _current_heartbeat_period(self) -> float:
        if self._heartbeat_fixed_s is not None:
            return self._heartbeat_fixed_s
        return heartbeat_period_s(self._link_timeout_ms, self.time_scale)

    def _note_info(self, info: rig_pb2.Info) -> None:
        """Follow the board's link timeout (any Info answer carries the current one)."""
        if info.link_timeout_ms == 0:
            return
        with self._heartbeat_changed:
            self._link_timeout_ms = int(info.link_timeout_ms)
            if self._heartbeat_thread is not None:
                self._heartbeat_period_s = self._current_heartbeat_period()
                self._heartbeat_changed.notify_all()

    def _heartbeat_loop(self) -> None:
        stop = self._heartbeat_stop
        while True:
            with self._heartbeat_changed:
                while True:
                    if stop.is_set():
                        return
                    # Any request counts as link activity: beat only after a quiet period.
                    wait_s = self._last_request_s + self._heartbeat_period_s - time.monotonic()
                    if wait_s <= 0:
                        break
                    self._heartbeat_changed.wait(wait_s)
            try:
                self.heartbeat()
                self.heartbeats_sent += 1
            except Exception as error:  # counted and kept; the next beat tries again
                self.heartbeat_failures += 1
                self.heartbeat_error = error
                if self._link_failure is not None:
                    return  # the port is gone: nothing more to keep alive

    # ------------------------------------------------------------------ telemetry

    def next_telemetry(self, timeout: float) -> rig_pb2.Telemetry:
        """Oldest queued telemetry, waiting up to timeout seconds for one to arrive."""
        deadline = time.monotonic() + timeout
        with self._state:
            while not self._telemetry:
                self._raise_link_failure()
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    note = ""
                    if self.heartbeat_error is not None:
                        note = f" (last heartbeat failure: {self.heartbeat_error})"
                    raise RigTimeoutError(
                        f"no telemetry from {self.port_path} within {timeout:g} s{note}")
                self._state.wait(remaining)
            return self._telemetry.popleft()

    def drain_telemetry(self) -> list[rig_pb2.Telemetry]:
        """Everything queued so far. The reader sorts board messages in arrival order, so the
        telemetry the board sent before the answer to a request that returned is included."""
        with self._state:
            items = list(self._telemetry)
            self._telemetry.clear()
            return items

    def wait_frame_error(self, timeout: float) -> rig_pb2.FrameError:
        """The next FrameError from the board that this method has not returned yet (each is
        returned once, in arrival order), waiting up to timeout seconds for one."""
        deadline = time.monotonic() + timeout
        with self._state:
            while self.frame_error_count == self._frame_errors_handed:
                self._raise_link_failure()
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise RigTimeoutError(
                        f"no frame error from {self.port_path} within {timeout:g} s")
                self._state.wait(remaining)
            oldest_kept = self.frame_error_count - len(self.frame_errors)
            self._frame_errors_handed = max(self._frame_errors_handed, oldest_kept)
            error = self.frame_errors[self._frame_errors_handed - oldest_kept]
            self._frame_errors_handed += 1
            return error

    # ------------------------------------------------------------------ internals

    @staticmethod
    def _expected_body(body_field: str) -> str | None:
        try:
            return ANSWER_BODY[body_field]
        except KeyError:
            raise ValueError(f"{body_field!r} is not a request this client knows (one of "
                             f"{', '.join(sorted(ANSWER_BODY))})") from None

    def _next_seq(self) -> int:
        with self._state:
            self._seq = self._seq % SEQ_MAX + 1  # 1 .. 2**32-1, wrapping; 0 means "unknown"
            return self._seq

    def _write(self, data: bytes, request: bool = False) -> None:
        try:
            with self._write_lock:
                self._serial.write(data)
                self._serial.flush()
                if request:
                    self._last_request_s = time.monotonic()
        except (serial.SerialException, OSError) as error:
            raise RigLinkError(f"cannot write to rig port {self.port_path}: {error}") from error

    def _raise_link_failure(self) -> None:
        if self._link_failure is not None:
            raise RigLinkError(str(self._link_failure)) from self._link_failure

    def _exchange(self, wire: bytes, seqs: list[int], what: str, expected: str | None,
                  attempt_note: str) -> rig_pb2.Response:
        """Register a waiter for every seq of this call, write wire, wait for the answer."""
        waiter = _Waiter(expected)
        with self._state:
            self._raise_link_failure()
            for seq in seqs:
                self._waiters[seq] = waiter
            frame_errors_before = self.frame_error_count
            corrupt_before = self.corrupt_frames
        try:
            self._write(wire, request=True)
            deadline = time.monotonic() + self.timeout
            with self._state:
                while waiter.response is None:
                    if waiter.frame_error is not None:  # the board read our seq, then failed
                        raise RigFrameError(waiter.frame_error.error,
                                            waiter.frame_error.bad_frames, what)
                    self._raise_link_failure()
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        self._raise_no_answer(seqs[-1], what, waiter, attempt_note,
                                              frame_errors_before, corrupt_before)
                    self._state.wait(remaining)
        finally:
            with self._state:
                for seq in seqs:
                    self._waiters.pop(seq, None)
        response = waiter.response
        if response.error != rig_pb2.OK:
            raise RigError(what, response.error, response.model_check)
        if response.WhichOneof("body") == "info":
            self._note_info(response.info)
        return response

    def _raise_no_answer(self, seq, what, waiter, attempt_note, frame_errors_before,
                         corrupt_before) -> None:
        """Called with _state held when the deadline passed."""
        if self.frame_error_count > frame_errors_before:
            last = self.frame_errors[-1]
            raise RigFrameError(last.error, last.bad_frames)
        notes = [attempt_note] if attempt_note else []
        if waiter.wrong_bodies:
            notes.append(f"discarded {len(waiter.wrong_bodies)} answer(s) under its seq "
                         f"carrying {', '.join(sorted(set(waiter.wrong_bodies)))} instead of "
                         f"{waiter.expected or 'no body'}")
        if self.corrupt_frames > corrupt_before:
            notes.append(f"{self.corrupt_frames - corrupt_before} corrupt board frame(s) "
                         f"meanwhile, the last: {self.link_problems[-1]}")
        raise RigTimeoutError(
            f"no answer to {what} (seq {seq}) from {self.port_path} within {self.timeout:g} s"
            + "".join(f"; {note}" for note in notes))

    def _read_loop(self) -> None:
        """The reader thread: read what the port has, sort it, until close()."""
        while not self._closing.is_set():
            try:
                data = self._serial.read(max(1, self._serial.in_waiting))
            except (serial.SerialException, OSError) as error:
                if self._closing.is_set():
                    return
                with self._state:
                    self._link_failure = RigLinkError(
                        f"cannot read from rig port {self.port_path}: {error}")
                    self._state.notify_all()
                return
            if data:
                self._sort(self._decoder.feed(data))

    def _sort(self, items: list) -> None:
        with self._state:
            for item in items:
                if isinstance(item, FramingError):
                    self._note_corrupt(f"corrupt frame from the board: {item}")
                    continue
                message = rig_pb2.BoardMessage()
                try:
                    message.ParseFromString(item)
                except DecodeError as error:
                    self._note_corrupt(f"board frame is not a rig.BoardMessage: {error}")
                    continue
                self.received_payloads.append(item)
                kind = message.WhichOneof("kind")
                if kind == "response":
                    self._deliver(message.response)
                elif kind == "telemetry":
                    if len(self._telemetry) == TELEMETRY_QUEUE_LENGTH:
                        self._telemetry.popleft()
                        self.telemetry_dropped += 1
                    self._telemetry.append(message.telemetry)
                elif kind == "frame_error":
                    self.frame_errors.append(message.frame_error)
                    self.frame_error_count += 1
                    waiter = self._waiters.get(message.frame_error.seq)
                    if message.frame_error.seq != 0 and waiter is not None:
                        waiter.frame_error = message.frame_error
                else:
                    self._note_corrupt("board message carries no response, telemetry or frame error")
            self._state.notify_all()

    def _note_corrupt(self, problem: str) -> None:
        self.corrupt_frames += 1
        self.link_problems.append(f"{self.port_path}: {problem}")

    def _deliver(self, response: rig_pb2.Response) -> None:
        waiter = self._waiters.get(response.seq)
        if waiter is None or waiter.response is not None:
            self.discarded_responses += 1
            return
        body = response.WhichOneof("body")
        if response.error == rig_pb2.OK and body != waiter.expected:
            self.discarded_responses += 1
            waiter.wrong_bodies.append(body or "no body")
            return
        waiter.response = response
