"""The check that the test session leaves no process behind (tests/conftest.py) sees what this
session started, orphans included, and nothing else on the machine."""
import os
import signal
import subprocess

from process_table import SESSION_MARKER, session_processes


def orphan(env):
    """A `sleep` whose parent shell has exited: adopted by init, no descendant of pytest."""
    shell = subprocess.run(["sh", "-c", "sleep 60 >/dev/null 2>&1 & echo $!"], env=env,
                           capture_output=True, text=True, check=True)
    return int(shell.stdout)


def test_an_orphan_of_this_session_is_found_and_another_sessions_is_not():
    mine = orphan(dict(os.environ))
    foreign_env = dict(os.environ, **{SESSION_MARKER: "another-session"})
    foreign = orphan(foreign_env)
    try:
        found = {p.pid for p in session_processes(os.getpid(), os.environ[SESSION_MARKER])}
        assert mine in found
        assert foreign not in found
        child = subprocess.Popen(["sleep", "60"], env=foreign_env)  # a descendant: ours whatever its env
        try:
            assert child.pid in {p.pid for p in session_processes(os.getpid(), "no marker")}
        finally:
            child.kill()
            child.wait()
    finally:
        for pid in (mine, foreign):
            os.kill(pid, signal.SIGKILL)
