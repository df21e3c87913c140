"""Fixtures that run the virtual Due (build/firmware/sim/virtual_due) with a DAC tap and a client.

Tests needing the binary are skipped, naming the build command, only when it is not built; under
make test (RIG_REQUIRE_BUILD=1, tests/build_required.py) they fail instead.
"""

from dataclasses import dataclass

import pytest
from build_required import missing

from host.rig.client import RigClient
from host.rig.dac_tap import DacTap
from host.rig.virtual_due import VirtualDue, VirtualDueNotBuilt, find_binary

# Every process a test starts exits by itself after this long, even if the test crashes.
MAX_RUNTIME_S = 60


@dataclass
class Rig:
    due: VirtualDue
    tap: DacTap
    client: RigClient | None


@pytest.fixture(scope="session")
def virtual_due_binary():
    try:
        return find_binary()
    except VirtualDueNotBuilt as error:
        missing(str(error))


@pytest.fixture
def start_rig(virtual_due_binary):
    """start_rig(time_scale=1, store=None, connect=True, timeout=2.0, extra_args=(),
    max_runtime_s=60) -> Rig; everything started is torn down after the test."""
    started = []

    def start(time_scale=1.0, store=None, connect=True, timeout=2.0, extra_args=(),
              max_runtime_s=MAX_RUNTIME_S):
        tap = DacTap()
        due = VirtualDue(binary=virtual_due_binary, dac_udp_port=tap.port, time_scale=time_scale,
                         store=store, max_runtime_s=max_runtime_s, extra_args=tuple(extra_args))
        rig = Rig(due=due, tap=tap, client=None)
        started.append(rig)
        due.start()
        if connect:
            rig.client = RigClient(due.pty_path, timeout=timeout)
        return rig

    yield start
    for rig in started:
        if rig.client is not None:
            rig.client.close()
        rig.due.stop()
        rig.tap.close()
        assert not rig.tap.errors, f"malformed DAC tap datagrams: {rig.tap.errors[:3]}"


@pytest.fixture
def rig(start_rig):
    return start_rig()
