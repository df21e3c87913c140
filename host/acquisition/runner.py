"""One session of an acquisition run: the plan's remaining steps on a board, one sample each,
every sample committed before the next step starts; the valves vented however the session ends.

A session ends when the plan is done, after ``stop_after`` samples, on a stop
(host.rig.valve_session.Stopped: Ctrl-C, SIGTERM, SIGHUP, or host estop / host vent from another
terminal), when the link to the board fails (USB unplug: RigLinkError), when the board refuses (a
latched fault, e.g. the e-stop) or when the tracker fails. Every one of these vents from the host
when the link still works; when the host is killed (kill -9, power cut of the PC) the board vents
by itself after its link timeout. The step under way when a session ends is not stored: a resume
takes it again, so no sample is lost and none is taken twice.

Link timeout and time scale: the board's link timeout runs on its clock, which a virtual Due at
``--time-scale K`` runs K times faster than real time; the host's heartbeat (a quarter of the
timeout, in real time) must fit in. Below MIN_REAL_LINK_TIMEOUT_S of real time the session
leases a longer link timeout for itself (proto/README.md, "The link-timeout lease"), records it
and ends the lease at its end; a host killed meanwhile cannot leave it raised, because the board
ends the lease at the link loss that follows.
"""
from __future__ import annotations

import hashlib
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from host.acquisition.sampling import RealClock, SamplingSettings, measure_steady
from host.acquisition.store import RunStore, Sample, utc_now
from host.plans import format_duration
from host.rig import rig_pb2
from host.rig.link_timeout import link_timeout_for
from host.rig.errors import RigError, RigFrameError, RigLinkError
from host.rig.valve_session import Stopped
from host.tracking.base import TrackerError

MAX_LINK_LOSS_RETAKES = 3             # link losses in a row before the session gives up

COMMAND_LOG_COLUMNS = "step,{inputs},t_s"


class BoardRefused(RuntimeError):
    """The board cannot run this plan as it is (limits, channels, fault state)."""


# ----------------------------------------------------------------------------- identities
def plan_sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def board_identity(info) -> dict:
    """What a resume compares: the board and its firmware, channels and digit limits."""
    return {"board_id": info.board_id, "firmware_version": info.firmware_version,
            "protocol_version": int(info.protocol_version), "channel_count": int(info.channel_count),
            "max_digit": [int(v) for v in info.max_digit]}


def differences(recorded: dict, current: dict) -> list[str]:
    """'key: recorded -> current' for every key whose value differs."""
    return [f"{key} {recorded.get(key)!r} -> {current.get(key)!r}"
            for key in sorted(set(recorded) | set(current)) if recorded.get(key) != current.get(key)]


def tracker_identity(spec: str, frame: str | None) -> dict:
    """What a resume compares of the tracker: its kind (not a socket path, which changes when a
    standing rig restarts), its Aurora tool, and the frame its positions are in."""
    from host.tracking.select import parse_tracker_spec
    kind, options = parse_tracker_spec(spec)
    identity = {"kind": kind, "frame": frame}
    if kind == "aurora" and "tool" in options:
        identity["tool"] = options["tool"]
    return identity


def check_board_ready(plan, info, status) -> None:
    """Refuse a board in the latched fault state or playing a trajectory (it would refuse the
    digits), or one that would change the plan's digits."""
    if status.fault:
        raise BoardRefused(f"the board is in the latched fault state "
                           f"{rig_pb2.FaultCause.Name(status.fault)}: clear it with host "
                           "clear-fault (after checking why), then run again")
    if status.playback in (rig_pb2.PLAYBACK_PLAYING, rig_pb2.PLAYBACK_PAUSED):
        doing = "playing" if status.playback == rig_pb2.PLAYBACK_PLAYING else "paused in"
        raise BoardRefused(f"the board is {doing} a trajectory"
                           + (" (standalone)" if status.standalone else "")
                           + ": stop it with host vent, then run again")
    check_plan_against_board(plan, info)


def check_plan_against_board(plan, info) -> None:
    """Refuse a plan the board would change: more channels than it has, digits above its limits
    (it would clamp them and the sample would not be the planned one)."""
    where = plan.source or "plan"
    if plan.n_channels > info.channel_count:
        raise BoardRefused(f"{where}: {plan.n_channels} channels, the board has {info.channel_count}")
    limits = np.asarray(list(info.max_digit)[:plan.n_channels])
    over = plan.digits > limits
    if over.any():
        step, channel = np.argwhere(over)[0]
        raise BoardRefused(f"{where}: step {step} sets channel {channel} to {plan.digits[step, channel]}, "
                           f"above the board's limit {limits[channel]}: raise it with host "
                           f"set-limits --max-digit ... (the plan's limits are "
                           f"{' '.join(map(str, plan.limits))})")


# ----------------------------------------------------------------------------- command log
def command_log_path(run_path, session: int) -> Path:
    """Where an external-tracker session writes its command log: beside the run file."""
    run_path = Path(run_path)
    return run_path.with_name(f"{run_path.stem}.commands-{session}.csv")


class CommandLog:
    """``step,u0..u{N-1},t_s`` for `host import-c3d`, one line per stored sample, each fsynced."""

    def __init__(self, path, n_channels: int, capture_start_utc: str):
        self.path = Path(path)
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._file = open(self.path, "a", encoding="utf-8")
        if new:
            self._file.write(f"# capture start {capture_start_utc}; t_s: seconds from it\n")
            self._file.write(COMMAND_LOG_COLUMNS.format(
                inputs=",".join(f"u{i}" for i in range(n_channels))) + "\n")
            self._sync()

    def add(self, step: int, digits, t_s: float) -> None:
        self._file.write(f"{step},{','.join(str(int(v)) for v in digits)},{t_s:.6f}\n")
        self._sync()

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def write_command_log(path, samples, n_channels: int, capture_start_utc: str) -> None:
    """A session's command log rebuilt from its stored samples (written whole, then renamed)."""
    path = Path(path)
    temporary = path.with_name(path.name + ".tmp")
    if temporary.exists():
        temporary.unlink()
    log = CommandLog(temporary, n_channels, capture_start_utc)
    try:
        for s in samples:
            log.add(s.step, s.applied, s.capture_t_s)
    finally:
        log.close()
    os.replace(temporary, path)


# ----------------------------------------------------------------------------- the session
@dataclass
class SessionResult:
    session: int
    taken: int = 0              # samples stored in this session
    flagged: int = 0            # of them flagged
    retaken: int = 0            # steps taken again after the board vented on link loss
    end_reason: str = ""
    vent: str = ""              # how the valves were vented at the end
    error: str | None = None    # why the session stopped early (None: done or --stop-after)
    interrupted_by: Stopped | None = None  # the stop that ended the session (its exit code)
    done: int = 0               # samples in the run after this session
    total: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        return self.done == self.total


class Session:
    """Runs the plan's remaining steps on ``client`` with ``tracker`` (None: external, the dwell
    is waited out and the command log written instead), storing each sample in ``store``."""

    def __init__(self, store: RunStore, plan, client, tracker, sampling: SamplingSettings, *,
                 details: dict, time_scale: float = 1.0, capture_start_epoch: float | None = None,
                 capture_start_utc: str | None = None, progress: bool = True,
                 stop_after: int | None = None, notes=(), clock=RealClock()):
        self.store, self.plan, self.client, self.tracker = store, plan, client, tracker
        self.sampling, self.details, self.time_scale = sampling, dict(details), float(time_scale)
        self.capture_start_epoch, self.capture_start_utc = capture_start_epoch, capture_start_utc
        self.progress, self.stop_after, self.clock = progress, stop_after, clock
        self.notes = list(notes)
        if tracker is None and capture_start_epoch is None:
            raise ValueError("an external tracker needs the capture start")

    # ------------------------------------------------------------------ set-up
    def _prepare_board(self, result: SessionResult) -> tuple[int, int]:
        client = self.client
        info = client.info()
        check_board_ready(self.plan, info, client.status())
        found = int(info.configured_link_timeout_ms or info.link_timeout_ms)
        used = link_timeout_for(found, self.time_scale)
        if used != found:
            client.lease_link_timeout(used)
            result.notes.append(f"link timeout leased at {used} board ms "
                                f"({used / self.time_scale:.0f} ms real at time scale "
                                f"{self.time_scale:g}) for this session, instead of {found}")
        client.start_heartbeat()
        # What the board sent before the heartbeat ran (a link loss while the timeout was still
        # short, with nothing set yet) says nothing about this session's samples.
        client.drain_telemetry()
        self.details.update(board=board_identity(info), link_timeout_found_ms=found,
                            link_timeout_ms=used, heartbeat_period_s=client.heartbeat_period)
        return found, used

    # ------------------------------------------------------------------ the loop
    def run(self) -> SessionResult:
        store, plan = self.store, self.plan
        result = SessionResult(session=0, total=len(plan), notes=list(self.notes))
        self.details.update(pid=os.getpid(), time_scale=self.time_scale)
        result.session = session = store.start_session(self.details)
        if self.tracker is None:
            self.details.update(command_log=str(command_log_path(store.path, session)),
                                capture_start_utc=self.capture_start_utc)
        log = None
        found = used = None
        try:
            found, used = self._prepare_board(result)
            store.update_session(session, self.details)
            for note in result.notes:
                store.event(session, "note", note)
            if self.tracker is None:
                log = CommandLog(self.details["command_log"], plan.n_channels,
                                 self.capture_start_utc)
            self._loop(result, log)
            result.end_reason = ("completed" if store.count() == len(plan)
                                 else f"stopped after {result.taken} samples (--stop-after)")
        except KeyboardInterrupt:  # no stop handlers installed (a caller outside the CLI)
            result.interrupted_by = Stopped("interrupted (Ctrl-C)", 130, "SIGINT")
            result.end_reason = result.error = "interrupted (Ctrl-C)"
        except Stopped as stop:
            result.interrupted_by = stop
            result.end_reason = result.error = stop.cause
        except (RigLinkError, RigFrameError) as error:  # unplugged, no answer, frames garbled
            result.end_reason = result.error = f"link to the board lost: {_one_line(error)}"
        except RigError as error:
            result.end_reason = result.error = f"the board refused: {_one_line(error)}"
        except BoardRefused as error:
            result.end_reason = result.error = f"not started: {error}"
        except TrackerError as error:
            result.end_reason = result.error = f"the tracker failed: {_one_line(error)}"
        except BaseException as error:
            result.end_reason = f"crashed: {type(error).__name__}: {_one_line(error)}"
            self._finish(result, session, found, used, log)
            raise
        self._finish(result, session, found, used, log)
        return result

    def _loop(self, result: SessionResult, log: CommandLog | None) -> None:
        store, plan, client = self.store, self.plan, self.client
        done = set(store.done_steps().tolist())
        remaining = [step for step in range(len(plan)) if step not in done]
        flagged_before = sum(s.flagged for s in store.samples()) if done else 0
        bar = tqdm(total=len(plan), initial=len(done), unit="sample", desc="acquire",
                   disable=not self.progress, dynamic_ncols=True, mininterval=0.5)
        per_step_s = self.sampling.dwell_s
        losses_in_a_row = 0
        try:
            index = 0
            while index < len(remaining):
                if self.stop_after is not None and result.taken >= self.stop_after:
                    return
                step = remaining[index]
                sample = self._take(step, session=result.session)
                telemetry = client.drain_telemetry()
                lost = [t for t in telemetry if t.WhichOneof("event") == "link_lost" and t.link_lost]
                faults = [t for t in telemetry if t.WhichOneof("event") == "fault_raised"]
                if faults:
                    raise RigError(f"step {step}: fault {rig_pb2.FaultCause.Name(faults[0].fault_raised)} "
                                   "raised during the sample", rig_pb2.ERR_FAULT)
                if lost:
                    losses_in_a_row += 1
                    result.retaken += 1
                    text = (f"step {step}: the board vented for link loss during the sample "
                            "(the heartbeat fell behind); taken again")
                    store.event(result.session, "link-loss", text)
                    bar.write(text)
                    if losses_in_a_row >= MAX_LINK_LOSS_RETAKES:
                        period = client.heartbeat_period
                        raise RigLinkError(
                            f"the board vented for link loss {losses_in_a_row} times in a row: the "
                            f"host's heartbeat (every {period * 1e3:.0f} ms real) did not reach it "
                            f"within its link timeout; the host is too busy for time scale "
                            f"{self.time_scale:g} (run it with a lower one)" if period else
                            f"the board vented for link loss {losses_in_a_row} times in a row")
                    continue
                losses_in_a_row = 0
                store.add_sample(sample)
                if log is not None:
                    log.add(step, sample.applied, sample.capture_t_s)
                result.taken += 1
                result.flagged += sample.flagged
                index += 1
                if self.sampling.settling:
                    per_step_s = sample.duration_s if result.taken == 1 else \
                        per_step_s + (sample.duration_s - per_step_s) / result.taken
                left_s = (len(remaining) - index) * per_step_s
                bar.set_postfix_str(f"flagged {flagged_before + result.flagged}, rig time left "
                                    f"{format_duration(left_s)}"
                                    + (f" ({format_duration(left_s / self.time_scale)} real)"
                                       if self.time_scale != 1 else ""), refresh=False)
                bar.update(1)
        finally:
            bar.close()

    def _take(self, step: int, session: int) -> Sample:
        plan = self.plan
        digits = [int(v) for v in plan.digits[step]]
        wall = utc_now()
        applied = self.client.set_digits(digits)
        capture_t_s = (time.time() - self.capture_start_epoch) if self.tracker is None else math.nan
        applied_digits = tuple(int(v) for v in applied.digits)[:plan.n_channels]
        reasons = []
        if applied.clamped or list(applied_digits) != digits:
            reasons.append(f"the board applied {' '.join(map(str, applied_digits))} instead of "
                           f"{' '.join(map(str, digits))} (clamped to its limits)")
        sample = Sample(step=step, session=session, digits=tuple(digits), applied=applied_digits,
                        pattern=str(plan.pattern[step]), level=int(plan.level[step]),
                        visit=int(plan.visit[step]), position_mm=np.full(3, np.nan),
                        wall_utc=wall, capture_t_s=capture_t_s)
        if self.tracker is None:
            self.clock.sleep(self.sampling.dwell_s / self.time_scale)
            sample.duration_s = self.sampling.dwell_s
        else:
            steady = measure_steady(self.tracker, self.sampling, self.time_scale, self.clock)
            sample.position_mm = steady.position_mm
            sample.readings, sample.valid_readings = steady.readings, steady.valid_readings
            sample.total_readings, sample.spread_mm = steady.total_readings, steady.spread_mm
            sample.quality, sample.speed_mm_s = steady.quality, steady.speed_mm_s
            sample.duration_s, sample.tracker_time_s = steady.duration_s, steady.start_time_s
            reasons += steady.reasons
        sample.reasons = reasons
        return sample

    # ------------------------------------------------------------------ the end
    def _finish(self, result: SessionResult, session: int, found, used, log) -> None:
        """Vent, put the board's link timeout back, close the log, record how it ended."""
        client = self.client
        try:
            client.stop_heartbeat()
            applied = client.vent()
            result.vent = f"vented by the host: digits {' '.join(str(v) for v in applied.digits)}"
        except Exception as error:  # noqa: BLE001 - the link may be gone; the board vents itself
            timeout = used or found
            after = (f" after its link timeout ({timeout} board ms = "
                     f"{timeout / self.time_scale / 1000:.3g} s real)" if timeout else
                     " after its link timeout")
            result.vent = (f"could not vent from the host ({_one_line(error)}): the board vents "
                           f"by itself{after}")
        else:
            if used is not None and used != found:
                try:
                    client.end_link_timeout_lease()
                    result.notes.append(f"link-timeout lease ended: {found} board ms again")
                except Exception as error:  # noqa: BLE001 - the board ends it at the link loss
                    result.notes.append(f"could not end the link-timeout lease ({_one_line(error)}): "
                                        "the board ends it at its next link loss")
        if log is not None:
            log.close()
        commits_ms = np.array(self.store.commit_seconds) * 1e3
        if commits_ms.size:
            self.details["durable_write_ms"] = {
                "samples": int(commits_ms.size), "mean": float(commits_ms.mean()),
                "p95": float(np.percentile(commits_ms, 95)), "max": float(commits_ms.max())}
        self.details["notes"] = result.notes
        self.store.update_session(session, self.details)
        self.store.event(session, "vent", result.vent)
        self.store.end_session(session, f"{result.end_reason}; {result.vent}")
        result.done = self.store.count()


def _one_line(error) -> str:
    return "; ".join(str(error).splitlines()) or type(error).__name__

