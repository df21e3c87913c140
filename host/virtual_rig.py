"""The simulated rig: a trajectory played on the virtual Due drives a simulated robot.

The board (the real firmware core in `virtual_due`) generates the trajectory points itself
(thesis eq. 4.3-4.5), inverts each with its on-board model and latches the digits into its
TLC5628; every latch reaches the host over the DAC tap. The simulated robot settles to the
digits the DAC holds during each point's dwell (the thesis' static, steady-state assumption),
and its tip is what a noise-free tracker would measure. This is the loop the real rig runs,
with the tracker and the robot simulated.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from host.rig import rig_pb2
from host.rig.client import RigClient
from host.rig.dac_tap import DacTap
from host.rig.virtual_due import VirtualDue

# The board's clock runs this many times faster than real time: a 5 s dwell takes 25 ms.
DEFAULT_TIME_SCALE = 200.0


@dataclass
class BoardRun:
    """One trajectory played on the board: per point the board's target, cluster, the DAC codes
    held during its dwell and the tip the robot reached there."""

    model_id: str
    targets: np.ndarray   # (n, 3) mm, as the board generated them
    clusters: np.ndarray  # (n,) cluster the on-board tree picked
    digits: np.ndarray    # (n, channels) DAC codes held during each dwell
    reached: np.ndarray   # (n, 3) mm

    @property
    def errors(self) -> np.ndarray:
        return np.linalg.norm(self.reached - self.targets, axis=1)


def held_codes(latches, points, channels):
    """The DAC codes in force during each point's dwell.

    Every commanded point is one LDAC pulse, so the playback's latches pair with its points in
    order (the last one, the vent after the final dwell, belongs to none). Each latch must carry
    the digits the board reported for its point: the DAC tap and the protocol agree, or the run
    is rejected.
    """
    if len(latches) < len(points):
        raise RuntimeError(f"{len(points)} points commanded but only {len(latches)} DAC latches seen")
    held = np.array([latch.codes[:channels] for latch in latches[:len(points)]], dtype=float)
    reported = np.array([list(point.digits)[:channels] for point in points], dtype=float)
    mismatch = np.flatnonzero(np.any(held != reported, axis=1))
    if mismatch.size:
        i = int(mismatch[0])
        raise RuntimeError(f"point {i}: the DAC latched {held[i].astype(int).tolist()} but the board "
                           f"reported {reported[i].astype(int).tolist()}")
    return held


def play_on_virtual_due(robot, shape, dwell_ms=5000, time_scale=DEFAULT_TIME_SCALE,
                        timeout_s=60.0, binary=None, **trajectory):
    """Load `shape` (line, circle, lemniscate; `trajectory` as for RigClient.load_trajectory)
    on a fresh virtual Due (`binary`, default: the built one), play it standalone and return
    the BoardRun through `robot`."""
    with DacTap() as tap, VirtualDue(binary=binary, dac_udp_port=tap.port, time_scale=time_scale,
                                     max_runtime_s=timeout_s + 10.0) as due, \
            RigClient(due.pty_path, timeout=2.0) as client:
        info = client.info()
        channels = int(info.channel_count)
        client.load_trajectory(shape, dwell_ms=dwell_ms, standalone=True, **trajectory)
        client.heartbeat()  # every latch before playback (boot) has reached the tap by now
        first_latch = len(tap.latches())
        client.play()
        points, done = [], False
        while not done:
            telemetry = client.next_telemetry(timeout_s)
            event = telemetry.WhichOneof("event")
            if event == "point_reached":
                points.append(telemetry.point_reached)
            done = event == "playback" and telemetry.playback == rig_pb2.PLAYBACK_DONE
        if points:  # the tap's datagrams may trail the pty: wait for the last point's latch
            tap.wait_for(lambda latch: True, timeout=2.0, after=first_latch + len(points) - 1)
        digits = held_codes(tap.latches()[first_latch:], points, channels)
    targets = np.array([(p.target.x, p.target.y, p.target.z) for p in points])
    return BoardRun(model_id=info.model_id.hex(), targets=targets,
                    clusters=np.array([p.cluster for p in points]),
                    digits=digits, reached=robot.tip(digits))
