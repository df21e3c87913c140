"""The learned-trajectory file: what `host learn-trajectory` keeps of its best pass, as
RUN/learned_trajectory.json (FILE_NAME), and what `host boot-trajectory store FILE` puts on a
board.

A learned trajectory is one whole-digit command per point, found on the rig by iterative
learning from the tracker, played by the board as it is (no model, no inverse: protocol 2's
digit trajectory, proto/README.md). The file is JSON, one object:

| field | type | meaning |
| --- | --- | --- |
| `format` | "softarm-learned-trajectory" | what the file is |
| `version` | 1 | this layout; a newer version is refused, naming it |
| `name` | string, non-empty | the trajectory's name (`lemniscate`, a CSV's stem); the board keeps its first 15 printable ASCII characters as a label |
| `kind` | "digits" | what each point commands: whole digits played without inverting |
| `channels` | 1..8 | N, the digits per point |
| `dwell_ms` | 1..3,600,000 | hold of each point, board ms (as the passes played it) |
| `rest_s` | 0..3600 | the vented rest before point 0, board seconds: every pass started after it, and every replay does |
| `targets` | n x 3 numbers | the tip each point aims at, mm (tracker frame): for reports |
| `digits` | n x N integers 0..255 | the learned command of each point, each within `board.max_digit` |
| `model_id` | 32 hex digits | the model whose inverse the learning started from |
| `passes` | >= 1 | the passes played |
| `kept_pass` | 1..passes | the pass whose commands `digits` are (the best one) |
| `pass_errors_mm` | passes x 2 numbers | per pass, the tip error measured over its points: mean, max (mm) |
| `error_mean_mm`, `error_max_mm` | numbers | the error at the kept pass: `pass_errors_mm[kept_pass - 1]` |
| `board` | object | what it was learned on: `board_id`, `firmware_version`, `protocol_version` (Info), `max_digit` (N limits, digits) |

So n points take the board's digit trajectory as they are (at most `Info.stored_capacity`, 256,
points); a board whose limits are lower clamps the points above them and flags each
(`PointReached.clamped`).

A learning result maps onto it directly: `LearnedTrajectory.from_learning(name, targets,
digits, dwell_ms, rest_s, model_id, pass_errors_mm, kept_pass, info)` takes the trajectory, the
kept pass's commands, the per-pass errors and the board's `Info` (board id, firmware and
protocol versions, limits) and fills in the rest. `save(path)` writes atomically (a reader never
sees half a file); `load(path)` checks every field and raises `LearnedTrajectoryError` (a
ValueError) with one line naming the file and the field.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from host.firmware_constants import MAX_CHANNELS, MAX_DWELL_MS, MAX_REST_MS

FILE_NAME = "learned_trajectory.json"  # in a learn-trajectory RUN folder
FORMAT = "softarm-learned-trajectory"
VERSION = 1
KIND = "digits"
MAX_REST_S = MAX_REST_MS / 1000.0  # the board's rest bound in seconds
FIELDS = ("format", "version", "name", "kind", "channels", "dwell_ms", "rest_s", "targets",
          "digits", "model_id", "passes", "kept_pass", "pass_errors_mm", "error_mean_mm",
          "error_max_mm", "board")
BOARD_FIELDS = ("board_id", "firmware_version", "protocol_version", "max_digit")


class LearnedTrajectoryError(ValueError):
    """A learned-trajectory file or value that is not one: one line naming the file and field."""


@dataclass
class LearnedTrajectory:
    """A learned trajectory (see the module docstring for every field's meaning)."""

    name: str
    targets: np.ndarray            # (n, 3) mm
    digits: np.ndarray             # (n, N) integers 0..255
    dwell_ms: int
    rest_s: float
    model_id: str                  # 32 hex digits
    kept_pass: int
    pass_errors_mm: np.ndarray     # (passes, 2): mean, max per pass
    board_id: str
    firmware_version: str
    protocol_version: int
    max_digit: tuple = field(default_factory=tuple)  # N limits the learning stayed within
    kind: str = KIND

    def __post_init__(self):
        # numpy scalars and whole-valued float digits (a learning's arrays) become plain values;
        # anything else is checked as given.
        self.targets = np.asarray(self.targets, dtype=float)
        digits = np.asarray(self.digits)
        if np.issubdtype(digits.dtype, np.floating) and np.all(np.isfinite(digits)) and \
                np.all(digits == np.round(digits)):
            digits = digits.astype(int)
        self.digits = digits
        self.pass_errors_mm = np.asarray(self.pass_errors_mm, dtype=float)
        self.max_digit = tuple(int(v) if isinstance(v, np.integer) else v for v in self.max_digit)
        for name in ("dwell_ms", "kept_pass", "protocol_version"):
            if isinstance(getattr(self, name), np.integer):
                setattr(self, name, int(getattr(self, name)))
        if isinstance(self.rest_s, (np.floating, np.integer)):
            self.rest_s = float(self.rest_s)
        _check(self)

    @property
    def channels(self) -> int:
        return int(self.digits.shape[1])

    @property
    def points(self) -> int:
        return int(self.digits.shape[0])

    @property
    def passes(self) -> int:
        return int(self.pass_errors_mm.shape[0])

    @property
    def error_mean_mm(self) -> float:
        return float(self.pass_errors_mm[self.kept_pass - 1, 0])

    @property
    def error_max_mm(self) -> float:
        return float(self.pass_errors_mm[self.kept_pass - 1, 1])

    @property
    def rest_ms(self) -> int:
        return int(round(self.rest_s * 1000.0))

    @classmethod
    def from_learning(cls, name, targets, digits, dwell_ms, rest_s, model_id, pass_errors_mm,
                      kept_pass, info) -> "LearnedTrajectory":
        """The file of a learning run: its trajectory (name, targets), the kept pass's commands
        (digits) and number, every pass's (mean, max) error, and the board's rig.Info."""
        return cls(name=name, targets=targets, digits=digits, dwell_ms=dwell_ms,
                   rest_s=rest_s, model_id=model_id, kept_pass=kept_pass,
                   pass_errors_mm=pass_errors_mm, board_id=info.board_id,
                   firmware_version=info.firmware_version,
                   protocol_version=int(info.protocol_version), max_digit=tuple(info.max_digit))

    def to_dict(self) -> dict:
        return {
            "format": FORMAT, "version": VERSION, "name": self.name, "kind": self.kind,
            "channels": self.channels, "dwell_ms": int(self.dwell_ms), "rest_s": float(self.rest_s),
            "targets": [[float(v) for v in row] for row in self.targets],
            "digits": [[int(v) for v in row] for row in self.digits],
            "model_id": self.model_id, "passes": self.passes, "kept_pass": int(self.kept_pass),
            "pass_errors_mm": [[float(v) for v in row] for row in self.pass_errors_mm],
            "error_mean_mm": self.error_mean_mm, "error_max_mm": self.error_max_mm,
            "board": {"board_id": self.board_id, "firmware_version": self.firmware_version,
                      "protocol_version": int(self.protocol_version),
                      "max_digit": [int(v) for v in self.max_digit]},
        }

    @classmethod
    def from_dict(cls, document, source: str = "") -> "LearnedTrajectory":
        """The trajectory a file's JSON object describes; LearnedTrajectoryError names `source`
        (the file) and the first field that is wrong."""
        where = f"{source}: " if source else ""
        if not isinstance(document, dict):
            raise LearnedTrajectoryError(f"{where}not a learned-trajectory file (a JSON object)")
        if document.get("format") != FORMAT:
            raise LearnedTrajectoryError(
                f"{where}format: {document.get('format')!r}, not a {FORMAT} file")
        version = document.get("version")
        if version != VERSION:
            raise LearnedTrajectoryError(
                f"{where}version: {version!r}; this host reads version {VERSION}"
                + (" (the file is newer: update the host)" if _is_int(version) and version > VERSION
                   else ""))
        missing = [name for name in FIELDS if name not in document]
        if missing:
            raise LearnedTrajectoryError(f"{where}{missing[0]}: missing")
        unknown = sorted(set(document) - set(FIELDS))
        if unknown:
            raise LearnedTrajectoryError(f"{where}{unknown[0]}: not a field of version {VERSION}")
        if document["kind"] != KIND:
            raise LearnedTrajectoryError(
                f"{where}kind: {document['kind']!r}; this host stores only {KIND!r} trajectories")
        board = document["board"]
        if not isinstance(board, dict):
            raise LearnedTrajectoryError(f"{where}board: must be an object with "
                                         f"{', '.join(BOARD_FIELDS)}")
        for name in BOARD_FIELDS:
            if name not in board:
                raise LearnedTrajectoryError(f"{where}board.{name}: missing")
        unknown = sorted(set(board) - set(BOARD_FIELDS))
        if unknown:
            raise LearnedTrajectoryError(f"{where}board.{unknown[0]}: not a field of version {VERSION}")
        targets = _matrix(document["targets"], "targets", where, integer=False)
        digits = _matrix(document["digits"], "digits", where, integer=True)
        errors = _matrix(document["pass_errors_mm"], "pass_errors_mm", where, integer=False)
        max_digit = board["max_digit"]
        if not isinstance(max_digit, list) or not all(_is_int(v) for v in max_digit):
            raise LearnedTrajectoryError(f"{where}board.max_digit: must be a list of integers")
        try:
            trajectory = cls(name=document["name"], targets=targets, digits=digits,
                             dwell_ms=document["dwell_ms"], rest_s=document["rest_s"],
                             model_id=document["model_id"], kept_pass=document["kept_pass"],
                             pass_errors_mm=errors, board_id=board["board_id"],
                             firmware_version=board["firmware_version"],
                             protocol_version=board["protocol_version"], max_digit=tuple(max_digit))
        except LearnedTrajectoryError as error:
            raise LearnedTrajectoryError(f"{where}{error}") from None
        # What the file states beside what it holds must agree with it.
        if not _is_int(document["channels"]) or document["channels"] != trajectory.channels:
            raise LearnedTrajectoryError(
                f"{where}channels: {document['channels']!r}, but digits has {trajectory.channels} "
                "per point")
        if not _is_int(document["passes"]) or document["passes"] != trajectory.passes:
            raise LearnedTrajectoryError(
                f"{where}passes: {document['passes']!r}, but pass_errors_mm has {trajectory.passes} rows")
        for name, value in (("error_mean_mm", trajectory.error_mean_mm),
                            ("error_max_mm", trajectory.error_max_mm)):
            if not _is_number(document[name]) or float(document[name]) != value:
                raise LearnedTrajectoryError(
                    f"{where}{name}: {document[name]!r}, but pass_errors_mm of the kept pass "
                    f"{trajectory.kept_pass} says {value!r}")
        return trajectory

    def save(self, path) -> Path:
        """Write the file atomically (a temporary file in the same folder, then renamed)."""
        path = Path(path)
        text = json.dumps(self.to_dict(), indent=1) + "\n"
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(handle, "w") as out:
                out.write(text)
                out.flush()
                os.fsync(out.fileno())
            os.replace(temporary, path)
        except BaseException:
            Path(temporary).unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path) -> "LearnedTrajectory":
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as error:
            raise LearnedTrajectoryError(f"{path}: cannot read: {error.strerror or error}") from None
        try:
            document = json.loads(text)
        except json.JSONDecodeError as error:
            raise LearnedTrajectoryError(f"{path}: not JSON (line {error.lineno}: {error.msg})") from None
        return cls.from_dict(document, str(path))


def is_learned_trajectory_file(path) -> bool:
    """True when path is a JSON file that says it is a learned trajectory (its format field)."""
    try:
        with open(path) as handle:
            document = json.load(handle)
    except (OSError, ValueError):
        return False
    return isinstance(document, dict) and document.get("format") == FORMAT


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _matrix(value, name, where, integer):
    """A JSON list of equal-length rows of numbers (integers) as a 2-D array."""
    kind = "integers" if integer else "numbers"
    if not isinstance(value, list) or not value:
        raise LearnedTrajectoryError(f"{where}{name}: must be a non-empty list of rows of {kind}")
    width = None
    for i, row in enumerate(value):
        if not isinstance(row, list) or not row:
            raise LearnedTrajectoryError(f"{where}{name}[{i}]: must be a list of {kind}")
        if width is not None and len(row) != width:
            raise LearnedTrajectoryError(
                f"{where}{name}[{i}]: {len(row)} values, the rows before it have {width}")
        width = len(row)
        for j, v in enumerate(row):
            if not (_is_int(v) if integer else _is_number(v)):
                raise LearnedTrajectoryError(f"{where}{name}[{i}][{j}]: {v!r} is not "
                                             f"{'an integer' if integer else 'a number'}")
    return np.array(value, dtype=int if integer else float)


def _check(t: LearnedTrajectory) -> None:
    """Every field within its bounds and consistent with the others (see the docstring)."""
    def fail(name, message):
        raise LearnedTrajectoryError(f"{name}: {message}")

    if not isinstance(t.name, str) or not t.name.strip():
        fail("name", f"must be a non-empty string, got {t.name!r}")
    if t.kind != KIND:
        fail("kind", f"{t.kind!r}; only {KIND!r}")
    if t.targets.ndim != 2 or t.targets.shape[1] != 3:
        fail("targets", f"must be n x 3 (x, y, z mm), got shape {t.targets.shape}")
    if not np.all(np.isfinite(t.targets)):
        row = int(np.flatnonzero(~np.all(np.isfinite(t.targets), axis=1))[0])
        fail(f"targets[{row}]", "not finite")
    if t.digits.ndim != 2 or not np.issubdtype(t.digits.dtype, np.integer):
        fail("digits", "must be n x N integers")
    if t.digits.shape[0] != t.targets.shape[0]:
        fail("digits", f"{t.digits.shape[0]} rows for {t.targets.shape[0]} targets")
    if not 1 <= t.digits.shape[1] <= MAX_CHANNELS:
        fail("channels", f"{t.digits.shape[1]} digits per point; a board has 1-{MAX_CHANNELS}")
    if len(t.max_digit) != t.digits.shape[1] or not all(
            _is_int(v) and 0 <= v <= 255 for v in t.max_digit):
        fail("board.max_digit", f"must be {t.digits.shape[1]} integers 0-255 (one per channel), "
                                f"got {list(t.max_digit)}")
    bad = np.argwhere((t.digits < 0) | (t.digits > np.asarray(t.max_digit)))
    if bad.size:
        i, c = (int(v) for v in bad[0])
        fail(f"digits[{i}][{c}]", f"{int(t.digits[i, c])} is outside 0-{t.max_digit[c]} "
                                  f"(board.max_digit of channel {c})")
    if not _is_int(t.dwell_ms) or not 1 <= t.dwell_ms <= MAX_DWELL_MS:
        fail("dwell_ms", f"must be an integer 1-{MAX_DWELL_MS} (board ms), got {t.dwell_ms!r}")
    if not _is_number(t.rest_s) or not (math.isfinite(t.rest_s) and 0 <= t.rest_s <= MAX_REST_S):
        fail("rest_s", f"must be a number 0-{MAX_REST_S:g} (board seconds), got {t.rest_s!r}")
    if not isinstance(t.model_id, str) or len(t.model_id) != 32 or any(
            c not in "0123456789abcdef" for c in t.model_id):
        fail("model_id", f"must be 32 lowercase hex digits, got {t.model_id!r}")
    errors = t.pass_errors_mm
    if errors.ndim != 2 or errors.shape[1] != 2 or errors.shape[0] < 1:
        fail("pass_errors_mm", f"must be one (mean, max) row per pass, got shape {errors.shape}")
    for i, (mean, largest) in enumerate(errors.tolist()):
        if not (math.isfinite(mean) and math.isfinite(largest) and 0 <= mean <= largest):
            fail(f"pass_errors_mm[{i}]", f"({mean!r}, {largest!r}) is not a mean and a max, "
                                         "0 <= mean <= max mm")
    if not _is_int(t.kept_pass) or not 1 <= t.kept_pass <= errors.shape[0]:
        fail("kept_pass", f"must be an integer 1-{errors.shape[0]} (the passes), got {t.kept_pass!r}")
    for name in ("board_id", "firmware_version"):
        if not isinstance(getattr(t, name), str) or not getattr(t, name):
            fail(f"board.{name}", f"must be a non-empty string, got {getattr(t, name)!r}")
    if not _is_int(t.protocol_version) or t.protocol_version < 1:
        fail("board.protocol_version", f"must be an integer >= 1, got {t.protocol_version!r}")
