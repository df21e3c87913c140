"""The simulated rig: the virtual Due, a simulated robot on its DAC outputs and a simulated
tracker on the robot's tip. Everything the host does with it (connect, upload, play, acquire,
read the tracker) is what it does with a real Due and a real tracker.

The robot is any callable mapping the digits the DAC holds, (n, N), to static tip positions,
(n, 3) mm, called in time order (`--robot package.module:function`; the pneumatic module by
default). A robot with a `sample_period_s` attribute has memory (hysteresis, creep, settling:
`host.sim.memory`) and is stepped once per period of board time with the digits held at each
instant; a memoryless one is asked only when the tracker reads. The tracker
(`host.tracking.SimulatedTracker`) adds Gaussian noise and dropouts; its clock is the board's,
in seconds, as the host estimates it from the DAC datagrams (each carries the board time of
its latch).
"""
from __future__ import annotations

import importlib
import threading
import time
from pathlib import Path

import numpy as np

from host.rig.dac_tap import DacTap
from host.rig.virtual_due import VirtualDue
from host.tracking.simulated import SimulatedTracker

# 5 s of board time take 0.1 s: an 80-point trajectory at a 5 s dwell plays in 8 s, and the host
# still has tens of real milliseconds to read the tracker at the end of each dwell.
DEFAULT_TIME_SCALE = 50.0
DEFAULT_NOISE_MM = 0.7  # the NDI Aurora's RMS (thesis 2.5.2.B)
DEFAULT_ROBOT = "host.sim.module:PneumaticModule"


class RobotError(ValueError):
    """A plug-in robot that cannot be used; the message names the robot and the problem."""


def _default_robot():
    from host.sim import PneumaticModule
    return PneumaticModule().tip


def load_robot(spec: str | None):
    """The robot callable `package.module:function` names (None: the pneumatic module).

    A class is instantiated with no arguments and its `tip` method taken when it has one (the
    simulated robots of host.sim), else the instance itself must be callable.
    """
    if spec is None or spec == DEFAULT_ROBOT:
        return _default_robot()
    module_name, sep, attribute = spec.partition(":")
    if not sep or not module_name or not attribute:
        raise RobotError(f"--robot {spec!r}: expected package.module:function")
    try:
        module = importlib.import_module(module_name)
    except Exception as error:  # any import failure of user code is the user's to read
        raise RobotError(f"--robot {spec!r}: cannot import {module_name} "
                         f"({type(error).__name__}: {error})") from None
    try:
        robot = getattr(module, attribute)
    except AttributeError:
        raise RobotError(f"--robot {spec!r}: {module_name} has no {attribute!r}") from None
    if isinstance(robot, type):
        try:
            instance = robot()
        except Exception as error:
            raise RobotError(f"--robot {spec!r}: {attribute}() failed ({type(error).__name__}: "
                             f"{error})") from None
        robot = getattr(instance, "tip", instance)
    if not callable(robot):
        raise RobotError(f"--robot {spec!r}: {attribute} is not callable")
    return robot


def call_robot(robot, digits: np.ndarray, name: str = "robot") -> np.ndarray:
    """robot(digits) checked: (n, 3) finite mm for digits (n, N), else RobotError."""
    try:
        tips = robot(digits)
    except Exception as error:
        raise RobotError(f"{name} failed on digits {digits[:1].tolist()}: "
                         f"{type(error).__name__}: {error}") from None
    tips = np.asarray(tips, dtype=float)
    if tips.shape != (len(digits), 3):
        raise RobotError(f"{name} returned shape {tips.shape} for {len(digits)} row(s) of digits; "
                         f"expected ({len(digits)}, 3) tip positions in mm")
    if not np.all(np.isfinite(tips)):
        raise RobotError(f"{name} returned non-finite tip positions for digits "
                         f"{digits[~np.all(np.isfinite(tips), axis=1)][:1].tolist()}")
    return tips


class SimulatedRig:
    """The virtual Due + simulated robot + simulated tracker. Use as a context manager.

    robot: callable (see the module doc; default: the pneumatic module), robot_name: what
    reports call it. channels: the regulators the robot takes (DAC outputs A.. in order).
    store: the virtual Due's flash file (kept across rigs: uploaded models, boot trajectory).
    """

    def __init__(self, robot=None, *, robot_name: str = DEFAULT_ROBOT, channels: int = 3,
                 noise_mm: float = DEFAULT_NOISE_MM, time_scale: float = DEFAULT_TIME_SCALE,
                 store: str | Path | None = None, seed: int | None = 0,
                 dropout_probability: float = 0.0, binary=None, max_runtime_s: float = 3600.0,
                 extra_args=()):
        if not (np.isfinite(time_scale) and time_scale > 0):
            raise ValueError(f"time scale must be a positive number, got {time_scale!r}")
        self.robot = robot if robot is not None else _default_robot()
        self.robot_name = robot_name
        self.channels = int(channels)
        self.time_scale = float(time_scale)
        self.noise_mm = float(noise_mm)
        self.seed = seed
        self._period = getattr(self.robot, "sample_period_s", None)
        self._tap = DacTap()
        self._due = VirtualDue(binary=binary, dac_udp_port=self._tap.port, time_scale=time_scale,
                               store=store, max_runtime_s=max_runtime_s,
                               extra_args=tuple(extra_args))
        self._lock = threading.Lock()
        self._stepped_s = None  # board time up to which a robot with memory has been stepped
        self._tip = None
        self._clock_offset_s = -np.inf  # board time - time scale x host time, best estimate
        self._latches_seen = 0
        self._history_ms: list[int] = []   # latch board times and codes (robots with memory)
        self._history_codes: list[tuple] = []
        self.tracker = SimulatedTracker(self._true_tip, noise_sigma_mm=noise_mm,
                                        dropout_probability=dropout_probability, seed=seed)

    # ------------------------------------------------------------------ life cycle
    def start(self) -> "SimulatedRig":
        """Start the virtual Due and ask the robot for its tip at rest; a robot that fails
        stops everything started (the caller gets the RobotError, no process is left)."""
        try:
            self._due.start()
            self._tap.wait_for(lambda latch: True, timeout=5.0)  # the boot latch (all zero)
            first = self._tap.latches()[0]
            zero = np.array([first.codes[:self.channels]], dtype=float)
            self._tip = call_robot(self.robot, zero, self.robot_name)[0]
        except BaseException:
            self.close()
            raise
        self._stepped_s = first.board_ms / 1000.0
        return self

    @property
    def port(self) -> str:
        return self._due.pty_path

    @property
    def virtual_due(self) -> VirtualDue:
        return self._due

    def close(self) -> None:
        self.tracker.close()
        self._due.stop()
        self._tap.close()

    def __enter__(self) -> "SimulatedRig":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ the plant
    def _take_new_latches(self) -> None:
        """Fold the latches received since the last call into the clock estimate (and, for a
        robot with memory, the history it is stepped through)."""
        new = self._tap.latches(self._latches_seen)
        self._latches_seen += len(new)
        for latch in new:
            self._clock_offset_s = max(self._clock_offset_s,
                                       latch.board_ms / 1000.0 - latch.received_s * self.time_scale)
            if self._period is not None:
                self._history_ms.append(latch.board_ms)
                self._history_codes.append(latch.codes[:self.channels])

    def board_time_s(self) -> float:
        """The board clock now, seconds: the latches' stamps against their arrival times (the
        least delayed datagram gives the estimate) carried forward at the time scale."""
        with self._lock:
            self._take_new_latches()
            return time.monotonic() * self.time_scale + self._clock_offset_s

    def held_digits(self) -> np.ndarray:
        """What the DAC holds now (the last latch), channels 0..N-1."""
        return np.array(self._tap.latest().codes[:self.channels], dtype=float)

    def _true_tip(self) -> tuple[float, np.ndarray]:
        """(board time s, the robot's tip now): the SimulatedTracker's source."""
        with self._lock:
            self._take_new_latches()
            now = time.monotonic() * self.time_scale + self._clock_offset_s
            if self._period is None:
                digits = np.array([self._tap.latest().codes[:self.channels]], dtype=float)
                self._tip = call_robot(self.robot, digits, self.robot_name)[0]
            elif now >= self._stepped_s + self._period:
                steps = int((now - self._stepped_s) // self._period)
                instants = self._stepped_s + self._period * np.arange(1, steps + 1)
                stamps = np.array(self._history_ms) / 1000.0
                held = np.searchsorted(stamps, instants, side="right") - 1
                codes = np.array(self._history_codes, dtype=float)
                self._tip = call_robot(self.robot, codes[np.maximum(held, 0)], self.robot_name)[-1]
                self._stepped_s = float(instants[-1])
                # latches before the one in force at the last instant are no longer needed
                keep = max(int(held[-1]), 0)
                del self._history_ms[:keep], self._history_codes[:keep]
            return now, self._tip.copy()
