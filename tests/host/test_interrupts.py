"""SIGINT ends the long learning commands (train, study with its joblib workers) within 2 s,
with one line and exit 130 (issue: bad input that escapes; train used to hang in numpy's pinv
on a coordinate of 1e308, which the data check now refuses before any work)."""
import os
import signal
import subprocess
import sys
import time

import pytest

from host.cli import main

CLI = "import sys; from host.cli import main; sys.exit(main())"
WITHIN_S = 2.0  # the bound, from the signal to the exit


@pytest.fixture(scope="module")
def big_data(tmp_path_factory):
    path = tmp_path_factory.mktemp("interrupts") / "data.csv"
    assert main(["simulate", "module", "--levels", "30", "--noise", "0.7", "--out", str(path)]) == 0
    return path  # 27,000 samples: a fit of many seconds


@pytest.mark.parametrize("argv", [
    ["train", "{data}", "--clusters", "4", "--order", "10", "--out", "{tmp}/m.json"],
    ["study", "{data}", "--clusters", "1-8", "--orders", "1-5", "--splits", "5", "--n-jobs", "2",
     "--no-progress", "--out", "{tmp}/study"],
], ids=["train", "study"])
def test_sigint_ends_the_command_within_2_s(argv, big_data, tmp_path):
    argv = [a.format(data=big_data, tmp=tmp_path) for a in argv]
    process = subprocess.Popen([sys.executable, "-c", CLI, *argv], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(2.0)  # imports done, the work under way
        assert process.poll() is None, "finished before the signal: the test needs more work"
        signalled = time.monotonic()
        os.kill(process.pid, signal.SIGINT)
        _, err = process.communicate(timeout=30)
        took = time.monotonic() - signalled
    finally:
        process.kill()
    assert process.returncode == 130, err
    assert err.strip().splitlines() == [f"host {argv[0]}: stopped: interrupted (Ctrl-C)"]
    assert took < WITHIN_S, f"{took:.2f} s from SIGINT to the exit"
