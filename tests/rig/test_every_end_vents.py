"""Every way a valve-moving command ends (issue: signals vent): SIGINT, SIGTERM and SIGHUP sent
to `host set-digits --hold`, `host play --mode streamed`, `host play --mode standalone`,
`host play stored` and `host acquire` while the valves are pressurised, each command a process of its own against a
standing simulated rig. Afterwards the DAC tap shows what the valves hold: vented (by the
host, which says so in one line, with no traceback) after SIGINT and SIGTERM everywhere and
after SIGHUP in hosted work; a standalone playback still playing after SIGHUP, to its end.
The exit codes are 130, 143, 129. Also: kill -9 leaves a standalone playback running, and
`host play --detach` leaves one running on purpose."""
import random
import re
import signal
import time

import pytest

from host.cli import main
from host.plans import grid_plan, save_plan
from host.rig import rig_pb2
from rig_process import PLAYING, host_process, pressurised, start_standing_rig, wait_until

TIME_SCALE = 20
CIRCLE = ["circle", "--centre", "0", "0", "-185", "--radius", "30", "--rotation-x", "10",
          "--spacing", "15"]  # 13 points
EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
CAUSE = {signal.SIGINT: "interrupted (Ctrl-C)", signal.SIGTERM: "terminated (SIGTERM)",
         signal.SIGHUP: "hung up (SIGHUP: the terminal went away)"}


@pytest.fixture(scope="module")
def rig(virtual_due_binary, tmp_path_factory):
    folder = tmp_path_factory.mktemp("ends")
    standing = start_standing_rig(virtual_due_binary, folder, TIME_SCALE, store=folder / "rig.flash")
    yield standing
    standing.close()


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ends_model")
    data, model = folder / "data.csv", folder / "model.json"
    assert main(["simulate", "module", "--levels", "10", "--noise", "0.7", "--out", str(data)]) == 0
    assert main(["train", str(data), "--clusters", "1", "--order", "3", "--out", str(model)]) == 0
    return model


@pytest.fixture
def board(rig):
    rig.reset()
    yield rig
    rig.reset()


def command_line(kind, rig, model, folder):
    board = ["--port", rig.port, "--time-scale", TIME_SCALE]
    if kind == "set-digits --hold":
        return ["set-digits", 30, 30, 30, "--hold", 60, *board]
    if kind == "acquire":
        plan = folder / "plan.csv"
        save_plan(grid_plan([82, 82, 82], 4, dwell_s=2.0), plan)  # 64 steps of 0.1 s real
        return ["acquire", plan, "--out", folder / "run.sqlite", *board, "--tracker", rig.tracker,
                "--no-progress"]
    if kind == "play stored":
        # the board's stored trajectory (no rest), which the board plays standalone
        assert main(["boot-trajectory", "store", *CIRCLE, "--dwell-ms", "2000", "--replace",
                     *map(str, board)]) == 0
        return ["play", "stored", *board, "--tracker", rig.tracker, "--no-progress",
                "--out", folder / "run"]
    mode = kind.split()[-1]
    return ["play", *CIRCLE, "--mode", mode, "--dwell-ms", 2000, "--model", model, *board,
            "--tracker", rig.tracker, "--no-progress", "--out", folder / "run"]


HOSTED = ("set-digits --hold", "play streamed", "acquire")
STANDALONE = ("play standalone", "play stored")
COMMANDS = HOSTED + STANDALONE


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP],
                         ids=["SIGINT", "SIGTERM", "SIGHUP"])
@pytest.mark.parametrize("kind", COMMANDS)
def test_a_signal_ends_the_command_in_one_line_and_the_valves_as_the_rule_says(
        kind, signum, board, model, tmp_path):
    process = host_process(*command_line(kind, board, model, tmp_path))
    try:
        # valves set by this command, then a moment later, wherever the command is by then
        seen = len(board.tap.latches())
        board.wait_for_latch(pressurised, after=seen)
        time.sleep(random.uniform(0.0, 0.15))
        process.send_signal(signum)
        signalled = len(board.tap.latches())
        out, err = process.communicate(timeout=20)
    finally:
        process.kill()
    assert process.returncode == EXIT[signum], (out, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    line = err.strip()
    command = "host play stored" if kind == "play stored" else f"host {kind.split()[0]}"
    assert line.startswith(f"{command}: stopped: {CAUSE[signum]}"), line
    status = board.status()
    if signum == signal.SIGHUP and kind in STANDALONE:
        # the host went away: the board plays on, to the end, and only then vents
        assert "the board plays the standalone trajectory on to its end" in line
        assert status.playback == rig_pb2.PLAYBACK_PLAYING and status.standalone
        assert pressurised(board.tap.latest())
        wait_until(lambda: board.status().playback == rig_pb2.PLAYBACK_DONE, timeout=20,
                   what="the end of the standalone playback")
        assert board.held() == (0, 0, 0)
        return
    # vented by the host: it says so, the DAC holds 0 since, and no playback goes on
    assert re.search(r"vented( by the host)?: digits 0 0 0", line), line
    vent = board.wait_for_latch(lambda latch: not pressurised(latch), after=max(0, signalled - 1))
    later = board.tap.latches()[board.tap.latches().index(vent):]
    assert not any(pressurised(latch) for latch in later), "pressurised again after the vent"
    assert board.held() == (0, 0, 0)
    assert status.playback not in PLAYING and list(status.digits) == [0, 0, 0]
    if kind == "acquire":
        assert "resume with: host acquire --resume" in line
    if kind.startswith("play"):
        assert "points.csv keeps the points measured" in line


def test_kill_9_leaves_a_standalone_playback_running_and_detach_leaves_one_on_purpose(
        board, tmp_path):
    process = host_process("play", *CIRCLE, "--dwell-ms", 2000, "--port", board.port,
                           "--time-scale", TIME_SCALE, "--tracker", board.tracker,
                           "--no-progress", "--out", tmp_path / "run")
    try:
        board.wait_for_latch(pressurised, after=len(board.tap.latches()))
        process.send_signal(signal.SIGKILL)
        process.wait(10)
    finally:
        process.kill()
    status = board.status()
    assert status.playback == rig_pb2.PLAYBACK_PLAYING and status.standalone
    wait_until(lambda: board.status().playback == rig_pb2.PLAYBACK_DONE, timeout=20,
               what="the end of the standalone playback")

    process = host_process("play", *CIRCLE, "--detach", "--dwell-ms", 2000, "--port", board.port,
                           "--time-scale", TIME_SCALE)
    out, err = process.communicate(timeout=20)
    assert process.returncode == 0, err
    assert "the board plays 13 points standalone" in out and "host vent" in out
    status = board.status()
    assert status.playback == rig_pb2.PLAYBACK_PLAYING and status.standalone
    assert pressurised(board.tap.latest())
    # and the lease it took for the start was ended by the host, which is gone
    assert not status.link_timeout_leased
