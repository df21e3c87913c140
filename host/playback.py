"""Open-loop trajectory playback on a board, measured by a tracker (thesis 4.2.3.C).

Two ways to play, the same measurement:

* standalone: the trajectory goes to the board (LoadTrajectory), the board generates the points
  (eq. 4.3-4.5) or takes the waypoints, inverts each with its on-board model and holds it for
  the dwell; the host follows the `point_reached` telemetry. The board does not need the host:
  if the host vanishes (kill -9, an unplugged PC, SIGHUP: the terminal went away) the board
  plays on to the end. An explicit stop (Ctrl-C, SIGTERM, `host estop` or `host vent` from
  another terminal) stops it and vents: the CLI runs playback inside
  `host.rig.valve_session.valve_session`, which holds that rule for every command that moves
  valves (`host play --detach` leaves a standalone playback running on purpose).
* streamed: the host inverts every target with the full model (any order, tree or minimum-error
  selection) and sends the digits (SetDigits), holding each for the dwell; the client's
  heartbeat keeps the link alive through long dwells, and the board vents at its link timeout
  if the host vanishes.

After each point's dwell, i.e. at its settled end (the last `settle_fraction` of it), the
tracker is read and its valid readings averaged: that steady tip is the point's measured
position. Every point is written to points.csv as soon as it is measured (flushed), so a run
that stops keeps the points measured so far; `on_point(point)` is called after each (the CLI's
progress bar). A fault or a link loss the board reports stops the playback with BoardStopped.
"""
from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from host.rig import rig_pb2
from host.rig.errors import BoardStopped

SETTLE_FRACTION = 0.2   # the tracker is read over a fifth of each dwell, at its settled end,
MARGIN_FRACTION = 0.1   # stopping a tenth of the dwell (at least 5 ms real) before the next
MIN_MARGIN_S = 0.005    # point: host and board clocks agree only to the link's latency
MODES = ("standalone", "streamed")
MIN_TELEMETRY_WAIT_S = 30.0  # a standalone point's telemetry is awaited this long, or 3 dwells


@dataclass
class MeasuredPoint:
    trajectory: str
    mode: str
    index: int
    target: np.ndarray        # (3,) mm
    digits: np.ndarray        # (N,) what the DAC latched
    cluster: int
    predicted_error_mm: float
    clamped: bool
    measured: np.ndarray      # (3,) mm, NaN when no valid reading
    readings: int
    status: str               # ok | no reading | late | link lost (counted only when ok)

    @property
    def error_mm(self) -> float:
        return float(np.linalg.norm(self.measured - self.target))


class PointsFile:
    """points.csv, one row per measured point, flushed as it is written."""

    def __init__(self, path: Path, channels: int):
        self.path = Path(path)
        self.channels = channels
        self._file = open(self.path, "w", newline="")
        self._writer = csv.writer(self._file, lineterminator="\n")
        self._writer.writerow(["trajectory", "mode", "index", "tx", "ty", "tz"]
                              + [f"u{i}" for i in range(channels)]
                              + ["x", "y", "z", "error_mm", "cluster", "predicted_error_mm",
                                 "clamped", "readings", "status"])
        self._file.flush()

    def write(self, p: MeasuredPoint) -> None:
        number = lambda v: "" if not math.isfinite(v) else repr(float(v))  # noqa: E731
        self._writer.writerow([p.trajectory, p.mode, p.index, *map(number, p.target),
                               *map(int, p.digits), *map(number, p.measured), number(p.error_mm),
                               p.cluster, number(p.predicted_error_mm), int(p.clamped), p.readings,
                               p.status])
        self._file.flush()

    def close(self) -> None:
        self._file.close()


READ_PAUSE_S = 0.0005  # between readings: a simulated tracker answers at once, the host's other
                      # threads (the link reader, the DAC tap) must still run


def steady_reading(tracker, until: float):
    """Mean of the valid readings taken from now until host time `until` (none when the window
    has passed already: a reading after it may see the next point)."""
    positions = []
    while time.monotonic() < until:
        reading = tracker.read()
        if reading.valid:
            positions.append(reading.position_mm)
        time.sleep(READ_PAUSE_S)
    if not positions:
        return np.full(3, np.nan), 0
    return np.mean(positions, axis=0), len(positions)


def _measure_window(started: float, dwell_real_s: float, settle_fraction: float):
    """(start, end) host times of the settled end of a dwell that started at `started`."""
    margin = max(MIN_MARGIN_S, MARGIN_FRACTION * dwell_real_s)
    end = started + dwell_real_s - margin
    return max(started, end - settle_fraction * dwell_real_s), end


class BoardClock:
    """Host time of a board time: the board's uptime stamps against when they were seen. A stamp
    is seen at least its delivery latency late (more when it waited in a queue), so the earliest
    host time per board time over all stamps is the estimate."""

    def __init__(self, time_scale: float):
        self.time_scale = float(time_scale)
        self._offset = math.inf  # host seconds at board time 0

    def observe(self, uptime_ms: int, seen: float | None = None) -> None:
        seen = time.monotonic() if seen is None else seen
        self._offset = min(self._offset, seen - uptime_ms / 1000.0 / self.time_scale)

    def host_time(self, uptime_ms: int) -> float:
        return self._offset + uptime_ms / 1000.0 / self.time_scale


@dataclass
class Trajectory:
    """One trajectory to play: a shape for the board and its host-computed points."""

    name: str
    targets: np.ndarray                     # (n, 3) mm, the host's points
    shape: str = "waypoints"                # line | circle | lemniscate | waypoints
    parameters: dict = field(default_factory=dict)  # LoadTrajectory keywords for a shape


def load_standalone(client, trajectory: Trajectory, dwell_ms: int):
    """Load the trajectory on the board to play standalone; the board's Status (the point count
    checked against the host's)."""
    if trajectory.shape == "waypoints":
        status = client.load_trajectory("waypoints", waypoints=trajectory.targets, dwell_ms=dwell_ms,
                                        standalone=True)
    else:
        status = client.load_trajectory(trajectory.shape, dwell_ms=dwell_ms, standalone=True,
                                        **trajectory.parameters)
    if status.point_count != len(trajectory.targets):
        raise BoardStopped(f"{trajectory.name}: the board generated {status.point_count} points, "
                           f"the host {len(trajectory.targets)}")
    return status


def play_standalone(client, tracker, trajectory: Trajectory, dwell_ms: int, time_scale: float,
                    points_file: PointsFile | None = None, settle_fraction=SETTLE_FRACTION,
                    timeout_s: float | None = None, on_point=None, start=None) -> list[MeasuredPoint]:
    """Load the trajectory on the board, play it standalone, measure every point. timeout_s:
    how long to wait for a point's telemetry (default: 3 dwells, at least 30 s).

    start: instead of loading and playing, a call that starts a playback of what the board
    holds and returns its Status (client.play_stored: the stored trajectory, whose points come
    from the telemetry); timeout_s must then cover its rest too."""
    if start is None:
        load_standalone(client, trajectory, dwell_ms)
        start = client.play
    dwell_real = dwell_ms / 1000.0 / time_scale
    if timeout_s is None:
        timeout_s = max(MIN_TELEMETRY_WAIT_S, 3 * dwell_real)
    client.drain_telemetry()
    clock = BoardClock(time_scale)
    status = start()
    channels = len(status.digits)
    clock.observe(status.uptime_ms)
    measured = []
    while True:
        telemetry = client.next_telemetry(timeout_s)
        clock.observe(telemetry.uptime_ms)
        event = telemetry.WhichOneof("event")
        if event == "playback" and telemetry.playback in (rig_pb2.PLAYBACK_DONE, rig_pb2.PLAYBACK_IDLE):
            break
        if event == "fault_raised":
            raise BoardStopped(f"{trajectory.name}: the board stopped the playback: fault "
                               f"{rig_pb2.FaultCause.Name(telemetry.fault_raised)} (the e-stop "
                               "input, or an estop request)")
        if event == "link_lost":
            raise BoardStopped(f"{trajectory.name}: the board stopped the playback: link lost")
        if event != "point_reached":
            continue
        reached = telemetry.point_reached
        # the point's dwell began when the board stamped it, however late its telemetry is read
        begin, end = _measure_window(clock.host_time(telemetry.uptime_ms), dwell_real, settle_fraction)
        time.sleep(max(0.0, begin - time.monotonic()))
        late = time.monotonic() >= end  # woken after the window: no reading can be trusted
        position, count = steady_reading(tracker, end)
        target = np.array([reached.target.x, reached.target.y, reached.target.z])
        point = MeasuredPoint(trajectory.name, "standalone", int(reached.index), target,
                              np.array(reached.digits[:channels]), int(reached.cluster),
                              float(reached.predicted_error_mm), bool(reached.clamped), position,
                              count, "late" if late else ("ok" if count else "no reading"))
        measured.append(point)
        if points_file is not None:
            points_file.write(point)
        if on_point is not None:
            on_point(point)
    return measured


def play_streamed(client, tracker, trajectory: Trajectory, digits: np.ndarray, dwell_ms: int,
                  time_scale: float, clusters=None, predicted=None, clamped=None,
                  points_file: PointsFile | None = None,
                  settle_fraction=SETTLE_FRACTION, on_point=None) -> list[MeasuredPoint]:
    """Send the host's digits point by point (SetDigits), holding each for the dwell."""
    dwell_real = dwell_ms / 1000.0 / time_scale
    n = len(trajectory.targets)
    clusters = np.zeros(n, dtype=int) if clusters is None else clusters
    predicted = np.full(n, np.nan) if predicted is None else predicted
    clamped = np.zeros(n, dtype=bool) if clamped is None else clamped
    measured = []
    client.drain_telemetry()  # what came before the first point says nothing about the points
    for i, (target, row) in enumerate(zip(trajectory.targets, digits)):
        applied = client.set_digits([int(d) for d in row])
        started = time.monotonic()
        start, end = _measure_window(started, dwell_real, settle_fraction)
        time.sleep(max(0.0, start - time.monotonic()))
        late = time.monotonic() >= end
        position, count = steady_reading(tracker, end)
        time.sleep(max(0.0, started + dwell_real - time.monotonic()))
        # A host that fell silent for the link timeout had the board vent during the dwell: the
        # tracker then saw the robot at rest, not at these digits (the next point re-arms).
        lost = any(t.WhichOneof("event") == "link_lost" for t in client.drain_telemetry())
        status = ("link lost" if lost else "late" if late else "ok" if count else "no reading")
        point = MeasuredPoint(trajectory.name, "streamed", i, np.asarray(target, dtype=float),
                              np.array(applied.digits), int(clusters[i]), float(predicted[i]),
                              bool(clamped[i] or applied.clamped), position, count, status)
        measured.append(point)
        if points_file is not None:
            points_file.write(point)
        if on_point is not None:
            on_point(point)
    client.vent()
    return measured


class PlaybackProgress:
    """A progress bar of one trajectory in one mode (tqdm on stderr): points done and the
    running mean tip error of the points measured so far. Pass it as on_point; close() it."""

    def __init__(self, trajectory: Trajectory, mode: str, disable: bool = False,
                 total: int | None = None):
        from tqdm import tqdm
        self._errors = []
        self._flagged = 0
        total = len(trajectory.targets) if total is None else total
        self._bar = tqdm(total=total, unit="point", desc=f"{trajectory.name} {mode}",
                         disable=disable, dynamic_ncols=True, mininterval=0.5)

    def __call__(self, point: MeasuredPoint) -> None:
        if point.status == "ok" and math.isfinite(point.error_mm):
            self._errors.append(point.error_mm)
        else:
            self._flagged += 1
        text = f"mean error {np.mean(self._errors):.2f} mm" if self._errors else "no point measured yet"
        if self._flagged:
            text += f", {self._flagged} flagged"
        self._bar.set_postfix_str(text, refresh=False)
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()

    def __enter__(self) -> "PlaybackProgress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def summarize(points: list[MeasuredPoint]) -> dict:
    """mean, std, max of the tip error (mm) over the points with a measurement."""
    errors = np.array([p.error_mm for p in points if p.status == "ok" and np.isfinite(p.error_mm)])
    if not errors.size:
        return {"points": len(points), "measured": 0}
    return {"points": len(points), "measured": int(errors.size), "mean_mm": float(errors.mean()),
            "std_mm": float(errors.std()), "max_mm": float(errors.max()),
            "flagged": sum(p.status != "ok" for p in points)}


TRAJECTORY_TITLES = {"line": "Straight Line", "circle": "Circle", "lemniscate": "8-Trajectory"}
MODE_TITLES = {"standalone": "on board (standalone)", "streamed": "host (streamed)"}


def report_markdown(results: dict, header: list[str]) -> str:
    """Thesis Table 4.4 layout: one row per inverse (mode), mean +- std per trajectory."""
    trajectories = list(dict.fromkeys(name for name, _ in results))
    modes = [m for m in MODES if any(mode == m for _, mode in results)]
    lines = [*header, "", "| Inverse | " + " | ".join(TRAJECTORY_TITLES.get(t, t) for t in trajectories)
             + " |", "| --- |" + " --- |" * len(trajectories)]
    for mode in modes:
        cells = []
        for name in trajectories:
            s = results.get((name, mode))
            cells.append("-" if not s or not s.get("measured") else
                         f"{s['mean_mm']:.2f} ± {s['std_mm']:.2f}")
        lines.append(f"| {MODE_TITLES[mode]} | " + " | ".join(cells) + " |")
    lines += ["", "Tip error in mm (mean ± std over the points of each trajectory), measured by the "
              "tracker at the settled end of each dwell."]
    flagged = [(n, m, s["flagged"]) for (n, m), s in results.items() if s.get("flagged")]
    if flagged:
        lines.append("Points without a steady reading (left out of the means): " + ", ".join(
            f"{n} {m}: {k}" for n, m, k in flagged) + ".")
    return "\n".join(lines) + "\n"


def plot_played(name: str, played: dict, path: Path) -> None:
    """Figures 4.31-4.33 style: targets and measured tips in xy, xz, yz, and the error along the
    path, one colour per mode."""
    from host.plots import plt
    fig, axes = plt.subplots(2, 2, figsize=(10, 8))
    views = ((0, 1, "x", "y"), (0, 2, "x", "z"), (1, 2, "y", "z"))
    colours = {"standalone": "tab:red", "streamed": "tab:blue"}
    any_points = next(iter(played.values()))
    targets = np.array([p.target for p in any_points])
    for ax, (i, j, a, b) in zip(axes.flat, views):
        ax.plot(targets[:, i], targets[:, j], "k.-", ms=3, lw=0.8, label="targets")
        ax.plot(targets[0, i], targets[0, j], "ko", ms=7)
        for mode, points in played.items():
            measured = np.array([p.measured for p in points])
            ax.plot(measured[:, i], measured[:, j], ".", color=colours[mode], ms=4,
                    label=MODE_TITLES[mode])
        ax.set_xlabel(f"{a} [mm]")
        ax.set_ylabel(f"{b} [mm]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    ax = axes[1, 1]
    for mode, points in played.items():
        errors = [p.error_mm for p in points]
        ax.plot([p.index for p in points], errors, ".-", color=colours[mode], ms=3, lw=0.8,
                label=f"{MODE_TITLES[mode]}: {np.nanmean(errors):.2f} mm")
    ax.set_xlabel("point along the path")
    ax.set_ylabel("tip error [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(TRAJECTORY_TITLES.get(name, name))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
