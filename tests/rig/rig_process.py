"""What the tests of how commands end share: a standing simulated rig the test owns (virtual
Due + simulated robot + tracker served on a socket + the DAC tap), and `host` commands run as
processes of their own, so that signals reach them as they reach a user's."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from host.rig import rig_pb2
from host.rig.client import RigClient
from host.simulated_rig import SimulatedRig
from host.tracking.remote import TrackerServer

CLI = "import sys; from host.cli import main; sys.exit(main())"


@dataclass
class StandingRig:
    sim: SimulatedRig
    server: TrackerServer
    socket: Path
    time_scale: float

    @property
    def port(self):
        return self.sim.port

    @property
    def tracker(self):
        return f"rig:{self.socket}"

    @property
    def tap(self):
        return self.sim._tap  # every latch the DAC made, with its board time

    def held(self):
        """What the DAC holds now (the last latch), channels 0..2."""
        return tuple(self.tap.latest().codes[:3])

    def wait_for_latch(self, predicate, after=0, timeout=20.0):
        return self.tap.wait_for(predicate, timeout, after=after)

    def status(self):
        """The board's Status through a client of the test's own (the port must be free)."""
        client = RigClient(self.port, timeout=2.0, time_scale=self.time_scale, control=False)
        try:
            return client.status()
        finally:
            client.close()

    def reset(self):
        """Vent, clear any fault, end any lease: the next test starts from a quiet board."""
        client = RigClient(self.port, timeout=2.0, time_scale=self.time_scale, control=False)
        try:
            client.vent()
            client.clear_fault()
            client.end_link_timeout_lease()
        finally:
            client.close()

    def close(self):
        self.server.close()
        self.sim.close()


def start_standing_rig(binary, folder, time_scale, name="rig", **options):
    sim = SimulatedRig(time_scale=time_scale, binary=binary, max_runtime_s=300, **options)
    sim.start()
    socket = Path(folder) / f"{name}.tracker"
    return StandingRig(sim, TrackerServer(sim.tracker, socket), socket, time_scale)


def host_process(*argv, env=None):
    """`host ARGV...` as a process of its own (stdout and stderr captured as text)."""
    return subprocess.Popen([sys.executable, "-c", CLI, *map(str, argv)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, **(env or {})))


def wait_until(condition, process=None, timeout=30.0, what="the condition"):
    deadline = time.monotonic() + timeout
    while not condition():
        if process is not None and process.poll() is not None:
            out, err = process.communicate()
            raise AssertionError(f"the command exited ({process.returncode}) before {what}: "
                                 f"{out}\n{err}")
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.002)


def pressurised(latch):
    return any(latch.codes[:3])


PLAYING = (rig_pb2.PLAYBACK_PLAYING, rig_pb2.PLAYBACK_PAUSED)
