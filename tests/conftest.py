"""Every test leaves no process behind: each process a test starts (a virtual Due, a `host`
command, a tracker peer) has ended when the test's fixtures are torn down, and none is left when
the session ends. Only this session's processes are looked at (tests/process_table.py), never
the machine's: other test suites may run beside this one."""
import os
import time
import uuid

import pytest

from process_table import SESSION_MARKER, session_processes

EXIT_GRACE_S = 3.0  # a process told to stop may take this long (a virtual Due vents first)
# Pools kept for reuse that end with the pytest process by design: joblib's loky workers (idle
# for minutes between studies) and multiprocessing's resource tracker.
POOLED = ("joblib.externals.loky", "multiprocessing.resource_tracker", "loky.backend")


def _ours():
    return [p for p in session_processes(os.getpid(), os.environ[SESSION_MARKER])
            if not any(pool in p.command for pool in POOLED)]


def _left_behind(known=frozenset()):
    """This session's processes not in `known`, after giving them the grace time to go."""
    deadline = time.monotonic() + EXIT_GRACE_S
    while True:
        left = [p for p in _ours() if p.pid not in known]
        if not left or time.monotonic() >= deadline:
            return left
        time.sleep(0.05)


def pytest_configure(config):
    os.environ[SESSION_MARKER] = f"{os.getpid()}-{uuid.uuid4().hex}"


@pytest.fixture(autouse=True)
def no_process_left_behind():
    """Fails the test that leaves a process running (and ends that process)."""
    before = {p.pid for p in _ours()}
    yield
    left = _left_behind(before)
    for process in left:
        try:
            os.kill(process.pid, 9)
        except ProcessLookupError:
            pass
    assert not left, "left running: " + "; ".join(f"pid {p.pid}: {p.command}" for p in left)


def pytest_sessionfinish(session, exitstatus):
    left = _left_behind()
    for process in left:
        try:
            os.kill(process.pid, 9)
        except ProcessLookupError:
            pass
    if left:
        session.config.pluginmanager.get_plugin("terminalreporter").write_line(
            "processes left running at the end of the session (ended now): "
            + "; ".join(f"pid {p.pid}: {p.command}" for p in left), red=True)
        session.exitstatus = 1
