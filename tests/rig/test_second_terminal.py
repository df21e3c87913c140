"""A second terminal can always stop the arm (issue: control socket): while `host play` or
`host acquire` holds the port, an e-stop from another process reaches the board through the
holder's control socket and vents within 100 ms of real time, and the holder stops with one
line naming the e-stop; `host estop`, `host vent` and `host status` use that socket when the
port is busy; a holder that does not answer within 200 ms is reported, naming the hardware
e-stop input, and the port is never taken by force."""
import json
import os
import signal
import socket
import stat
import time

import pytest

from host.cli import main
from host.plans import grid_plan, save_plan
from host.rig import control, rig_pb2
from host.rig.client import RigClient
from rig_process import host_process, pressurised, start_standing_rig, wait_until

TIME_SCALE = 20
CIRCLE = ["circle", "--centre", "0", "0", "-185", "--radius", "30", "--rotation-x", "10",
          "--spacing", "15"]
VENT_WITHIN_S = 0.100  # the bound, from the request leaving the second process


@pytest.fixture(scope="module")
def rig(virtual_due_binary, tmp_path_factory):
    standing = start_standing_rig(virtual_due_binary, tmp_path_factory.mktemp("second"),
                                  TIME_SCALE)
    yield standing
    standing.close()


@pytest.fixture
def board(rig):
    rig.reset()
    yield rig
    rig.reset()


def holder(kind, rig, folder):
    board = ["--port", rig.port, "--time-scale", TIME_SCALE, "--tracker", rig.tracker,
             "--no-progress"]
    if kind == "play":
        return host_process("play", *CIRCLE, "--mode", "standalone", "--dwell-ms", 4000, *board,
                            "--out", folder / "run")
    plan = folder / "plan.csv"
    save_plan(grid_plan([82, 82, 82], 4, dwell_s=4.0), plan)
    return host_process("acquire", plan, "--out", folder / "run.sqlite", *board)


def wait_for_control_socket(rig, process):
    wait_until(lambda: control.socket_path(rig.port).exists(), process,
               what="the holder's control socket")


@pytest.mark.parametrize("kind", ["play", "acquire"])
def test_an_estop_from_another_process_vents_within_100_ms_and_stops_the_holder(
        kind, board, tmp_path):
    process = holder(kind, board, tmp_path)
    try:
        board.wait_for_latch(pressurised, after=len(board.tap.latches()))
        wait_for_control_socket(board, process)
        before = len(board.tap.latches())
        sent = time.monotonic()
        answer = control.request(board.port, "estop", timeout_s=1.0)
        vent = board.wait_for_latch(lambda latch: not pressurised(latch), after=before)
        out, err = process.communicate(timeout=20)
    finally:
        process.kill()
    assert vent.received_s - sent < VENT_WITHIN_S, f"vented {vent.received_s - sent:.3f} s later"
    assert answer["status"].fault == rig_pb2.FAULT_ESTOP and answer["pid"] == process.pid
    assert process.returncode == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"host {kind}: stopped: emergency stop from another terminal "
                               f"(host estop, pid {os.getpid()})"), lines[0]
    assert "vented" in lines[0]
    status = board.status()
    assert status.fault == rig_pb2.FAULT_ESTOP and list(status.digits) == [0, 0, 0]
    assert status.playback != rig_pb2.PLAYBACK_PLAYING
    assert not control.socket_path(board.port).exists()  # the holder took it away


def test_host_estop_vent_and_status_go_through_the_holder(board, tmp_path, capsys):
    process = holder("play", board, tmp_path)
    try:
        board.wait_for_latch(pressurised, after=len(board.tap.latches()))
        wait_for_control_socket(board, process)
        assert main(["status", "--port", board.port, "--json"]) == 0
        record = json.loads(capsys.readouterr().out)
        assert record["playback"] == "playing" and f"pid {process.pid}" in record["through"]
        assert record["link_timeout_leased"] and record["link_timeout_ms"] == 5000
        assert record["configured_link_timeout_ms"] == 2000
        assert main(["vent", "--port", board.port]) == 0
        out = capsys.readouterr().out
        assert "vented: digits 0 0 0, playback stopped" in out and "which stops too" in out
        out, err = process.communicate(timeout=20)
    finally:
        process.kill()
    assert process.returncode == 2
    assert "stopped: vent from another terminal (host vent, pid" in err
    assert board.status().fault == rig_pb2.FAULT_NONE  # a vent latches nothing

    process = holder("acquire", board, tmp_path)
    try:
        board.wait_for_latch(pressurised, after=len(board.tap.latches()))
        wait_for_control_socket(board, process)
        assert main(["estop", "--port", board.port]) == 0
        out = capsys.readouterr().out
        assert out.startswith("emergency stop: outputs vented, playback stopped, fault latched")
        assert f"through the process holding the port (pid {process.pid})" in out
        process.communicate(timeout=20)
    finally:
        process.kill()
    assert process.returncode == 2


def test_a_holder_that_does_not_answer_within_200_ms_is_named_with_the_hardware_estop(
        board, capsys):
    # The port held by a client that serves no control socket, then by one whose socket
    # accepts and never answers (a holder whose threads are all stuck).
    silent_holder = RigClient(board.port, control=False)
    try:
        assert main(["estop", "--port", board.port]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "serves no control socket" in err and "pin 7" in err
        path = control.socket_path(board.port)
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        stuck = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        stuck.bind(str(path))
        stuck.listen(1)
        try:
            started = time.monotonic()
            assert main(["estop", "--port", board.port]) == 2
            waited = time.monotonic() - started
            err = capsys.readouterr().err.strip()
            assert err.count("\n") == 0
            assert "did not answer the e-stop within 200 ms" in err
            assert "the hardware e-stop input (pin 7 on the Due, active low) is the guarantee" in err
            assert waited < 5  # it gave up; it did not wait for the port
            assert main(["status", "--port", board.port]) == 2
            assert "did not answer the status within 200 ms" in capsys.readouterr().err
        finally:
            stuck.close()
            path.unlink()
    finally:
        silent_holder.close()
    assert board.status().fault == rig_pb2.FAULT_NONE  # nothing reached the board


def test_the_control_socket_is_private_and_named_after_the_real_port(board, tmp_path, monkeypatch):
    link = tmp_path / "rig0"
    link.symlink_to(board.port)
    assert control.socket_path(link) == control.socket_path(board.port)
    assert control.port_name("/dev/ttyACM0") == "ttyACM0"
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    assert control.socket_path(board.port).parent == tmp_path / "softarm"
    client = RigClient(str(link), time_scale=TIME_SCALE)
    try:
        assert client.control_error is None
        path = control.socket_path(board.port)
        assert stat.S_IMODE(path.stat().st_mode) == 0o600
        assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
        answer = control.request(str(link), "status")
        assert answer["pid"] == os.getpid() and answer["info"].board_id == "virtual-due"
    finally:
        client.close()
    assert not path.exists()
    monkeypatch.delenv("XDG_RUNTIME_DIR")
    assert control.socket_path(board.port).parent.name == f"softarm-{os.getuid()}"


def test_a_sigusr1_from_elsewhere_is_no_stop(board, tmp_path):
    process = holder("play", board, tmp_path)
    try:
        board.wait_for_latch(pressurised, after=len(board.tap.latches()))
        wait_for_control_socket(board, process)
        process.send_signal(signal.SIGUSR1)
        out, err = process.communicate(timeout=30)
    finally:
        process.kill()
    assert process.returncode == 0, err
    assert "circle standalone: 13 of 13 points measured" in out
