"""The bring-up commands (host status, vent, estop, clear-fault, set-digits, set-limits,
boot-trajectory) against the virtual Due (--port to one the test started, or --virtual) and,
for what the virtual Due does not know yet, the fake board."""

import json
from types import SimpleNamespace

import pytest
from serial.tools import list_ports

from fake_board import answer, fake_board, typed_answer  # noqa: F401 (fake_board: fixture)
from host.cli import main
from host.rig import rig_pb2
from host.rig.client import RigClient
from host.rig.discovery import ARDUINO_VID, DUE_PROGRAMMING_PID

COMMANDS = ["status", "vent", "estop", "clear-fault", "set-digits", "set-limits",
            "boot-trajectory"]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err):
    lines = err.splitlines()
    assert len(lines) == 1, err
    return lines[0]


def board_status(path):
    client = RigClient(path, timeout=2.0)
    try:
        return client.status()
    finally:
        client.close()


@pytest.fixture
def due(start_rig):
    """A virtual Due with a DAC tap and no client holding its port."""
    return start_rig(connect=False)


def latch_of(rig, digits, after=0, timeout=2.0):
    return rig.tap.wait_for(lambda l: l.codes[:len(digits)] == tuple(digits), timeout, after)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help_with_the_board_options(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert "usage: host " + command in out
    assert all(flag in out for flag in ("--port", "--virtual", "--time-scale", "--json"))


def test_status_summarises_the_board(due, capsys):
    code, out, _ = run(capsys, "status", "--port", due.due.pty_path)
    assert code == 0
    assert "virtual-due" in out and "3 channels" in out
    assert "digits        0 0 0 (limits 82 82 82)" in out
    assert "fault         none" in out
    assert "link          timeout 2000 ms, not lost" in out
    code, out, _ = run(capsys, "status", "--port", due.due.pty_path, "--json")
    record = json.loads(out)
    assert record["digits"] == [0, 0, 0] and record["max_digit"] == [82, 82, 82]
    assert record["playback"] == "idle" and record["fault"] == "none"
    assert len(record["model_id"]) == 32


def test_status_on_a_virtual_due_of_its_own(capsys):
    code, out, _ = run(capsys, "status", "--virtual", "--time-scale", "5", "--json")
    assert code == 0 and json.loads(out)["board_id"] == "virtual-due"


def test_status_leaves_a_standalone_playback_playing(due, capsys):
    client = RigClient(due.due.pty_path, timeout=2.0)
    client.load_trajectory("waypoints", waypoints=[(60.8, 0.0, -159.6)] * 2, dwell_ms=30000,
                           standalone=True)
    client.play()
    client.close()  # close, not the context manager: that would vent
    code, out, _ = run(capsys, "status", "--port", due.due.pty_path)
    assert code == 0 and "playing, point 0 of 2" in out and "standalone" in out
    assert board_status(due.due.pty_path).playback == rig_pb2.PLAYBACK_PLAYING


def test_set_digits_applies_and_the_board_vents_after_its_link_timeout(start_rig, capsys):
    rig = start_rig(time_scale=10, connect=False)
    code, out, _ = run(capsys, "set-digits", "10", "20", "30", "--port", rig.due.pty_path)
    assert code == 0 and "digits 10 20 30 applied" in out
    assert "vents them by itself after 2000 ms" in out
    pressurised = latch_of(rig, (10, 20, 30))
    vented = latch_of(rig, (0, 0, 0), after=rig.tap.latches().index(pressurised))
    assert 1950 <= vented.board_ms - pressurised.board_ms <= 2300


def test_set_digits_hold_keeps_them_through_several_link_timeouts(start_rig, capsys):
    rig = start_rig(time_scale=10, connect=False)  # link timeout 2000 board ms = 0.2 s real
    code, out, _ = run(capsys, "set-digits", "25", "26", "27", "--port", rig.due.pty_path,
                       "--time-scale", "10", "--hold", "0.6")
    assert code == 0 and "holding for 0.6 s" in out and "vented: digits 0 0 0" in out
    pressurised = latch_of(rig, (25, 26, 27))
    vented = latch_of(rig, (0, 0, 0), after=rig.tap.latches().index(pressurised))
    assert vented.board_ms - pressurised.board_ms >= 5500  # ~6000: the hold, not link loss
    assert not board_status(rig.due.pty_path).link_lost


def test_set_digits_reports_clamping_and_wants_one_digit_per_channel(due, capsys):
    code, out, _ = run(capsys, "set-digits", "100", "10", "10", "--port", due.due.pty_path,
                       "--json")
    record = json.loads(out)
    assert code == 0 and record["digits"] == [82, 10, 10] and record["clamped"]
    latches = len(due.tap.latches())
    for digits in (["1", "2", "3", "4"], ["1", "2"]):  # 1 2 used to apply 1 2 0
        code, _, err = run(capsys, "set-digits", *digits, "--port", due.due.pty_path)
        assert code == 2
        assert one_error_line(err) == (f"error: set-digits: {len(digits)} digit(s) given "
                                       f"({' '.join(digits)}), the board has 3 channels: give one "
                                       "per channel, channel 0 first (D0 D1 D2)")
    assert len(due.tap.latches()) == latches  # nothing moved
    code, _, err = run(capsys, "set-digits", "256", "--port", due.due.pty_path)
    assert code == 2 and "'256' is not a digit 0-255" in one_error_line(err)


def test_estop_latches_until_clear_fault(due, capsys):
    path = due.due.pty_path
    assert run(capsys, "set-digits", "30", "30", "30", "--port", path)[0] == 0
    code, out, _ = run(capsys, "estop", "--port", path)
    assert code == 0 and "fault         estop (latched" in out and "digits        0 0 0" in out
    code, _, err = run(capsys, "set-digits", "30", "30", "30", "--port", path)
    assert code == 2
    assert one_error_line(err).startswith("error: board refused set_digits: ERR_FAULT (")
    code, out, _ = run(capsys, "clear-fault", "--port", path, "--json")
    assert code == 0 and json.loads(out)["fault"] == "none" and json.loads(out)["digits"] == [0] * 3
    assert run(capsys, "set-digits", "30", "30", "30", "--port", path)[0] == 0


def test_vent_zeroes_every_channel(due, capsys):
    path = due.due.pty_path
    run(capsys, "set-digits", "40", "41", "42", "--port", path)
    pressurised = latch_of(due, (40, 41, 42))
    code, out, _ = run(capsys, "vent", "--port", path)
    assert code == 0 and out.startswith("vented: digits 0 0 0")
    vented = latch_of(due, (0, 0, 0), after=due.tap.latches().index(pressurised))
    assert vented.board_ms - pressurised.board_ms < 1000  # the vent, not the link timeout


def test_set_limits_for_the_two_modules(due, capsys):
    path = due.due.pty_path
    code, out, _ = run(capsys, "set-limits", "--module", "mckibben", "--link-timeout-ms",
                       "5000", "--port", path)
    assert code == 0 and "limits        117 117 117" in out and "link timeout  5000 ms" in out
    run(capsys, "set-digits", "110", "100", "90", "--port", path)
    code, out, _ = run(capsys, "set-limits", "--module", "silicone", "--port", path, "--json")
    record = json.loads(out)
    assert record["max_digit"] == [82] * 3 and record["digits"] == [82, 82, 82]  # lowered
    code, out, _ = run(capsys, "set-limits", "--max-digit", "60", "70", "80", "--port", path)
    assert code == 0 and "limits        60 70 80" in out


@pytest.mark.parametrize("argv, message", [
    (["--max-digit", "60", "70"], "--max-digit: give one value for every channel or one per "
                                  "channel (3), got 2"),
    ([], "set-limits: give --module, --max-digit or --link-timeout-ms"),
    (["--link-timeout-ms", "10"], "argument --link-timeout-ms: '10' is outside the board's "
                                  "50..600000 ms"),
    (["--module", "silicone", "--max-digit", "50"], "not allowed with argument --module"),
])
def test_set_limits_refuses_bad_options_in_one_line(due, capsys, argv, message):
    code, _, err = run(capsys, "set-limits", *argv, "--port", due.due.pty_path)
    assert code == 2 and message in one_error_line(err)


def test_boot_trajectory_show_and_clear(fake_board, capsys):
    stored = {"present": True}

    def handler(request):
        body = request.WhichOneof("body")
        if body == "get_info":
            trajectory = rig_pb2.StoredTrajectory(
                present=stored["present"], shape=rig_pb2.TRAJECTORY_CIRCLE, point_count=16,
                dwell_ms=5000, loops=2)
            return [answer(request, info=rig_pb2.Info(
                channel_count=3, persistent_storage=True, boot_trajectory=trajectory))]
        if body == "clear_boot_trajectory":
            stored["present"] = False
        return [typed_answer(request)]

    board = fake_board(handler)  # a protocol 1 board: it stores only boot trajectories
    code, out, _ = run(capsys, "boot-trajectory", "show", "--port", board.path)
    assert code == 0 and out == ("stored trajectory: circle, 16 points, dwell 5000 ms, rest 0 s, "
                                 "2 loop(s); played standalone after every reset\n")
    code, out, _ = run(capsys, "boot-trajectory", "show", "--port", board.path, "--json")
    assert json.loads(out)["boot_trajectory"] == {
        "kind": "targets", "shape": "circle", "name": "", "point_count": 16, "dwell_ms": 5000,
        "loops": 2, "rest_ms": 0, "plays_at_power_up": True, "learned": None}
    code, out, _ = run(capsys, "boot-trajectory", "clear", "--port", board.path)
    assert code == 0 and out == "stored trajectory removed\nstored trajectory: none stored\n"
    assert board.bodies().count("clear_boot_trajectory") == 1
    assert "vent" not in board.bodies()  # a query or a clear leaves the outputs alone


def test_a_board_refusal_is_one_line(fake_board, capsys):
    def handler(request):
        if request.WhichOneof("body") == "clear_boot_trajectory":
            return [answer(request, error=rig_pb2.ERR_STORAGE)]
        return [typed_answer(request)]

    code, _, err = run(capsys, "boot-trajectory", "clear", "--port", fake_board(handler).path)
    assert code == 2 and one_error_line(err) == (
        "error: board refused clear_boot_trajectory: ERR_STORAGE (the board has no persistent "
        "storage, or writing its flash failed)")


def test_without_port_the_due_is_discovered_and_its_programming_port_refused(monkeypatch, capsys):
    programming = SimpleNamespace(device="/dev/ttyACM0", vid=ARDUINO_VID,
                                  pid=DUE_PROGRAMMING_PID, serial_number=None)
    monkeypatch.setattr(list_ports, "comports", lambda: [programming])
    code, _, err = run(capsys, "status")
    assert code == 2 and "found only the Arduino Due's programming port /dev/ttyACM0" in \
        one_error_line(err)
    code, _, err = run(capsys, "vent", "--port", "/dev/ttyACM0")
    assert code == 2 and "/dev/ttyACM0 is the Arduino Due's programming port" in \
        one_error_line(err)
    monkeypatch.setattr(list_ports, "comports", lambda: [])
    code, _, err = run(capsys, "estop")
    assert code == 2 and "no Arduino Due native USB port" in one_error_line(err)


@pytest.mark.parametrize("argv, message", [
    (["status", "--port", "/dev/ttyACM-none", "--virtual"], "not allowed with argument --port"),
    (["status", "--port", "/dev/ttyACM-none"], "cannot open rig port /dev/ttyACM-none"),
    (["status", "--virtual", "--time-scale", "0"], "'0' must be a positive number"),
])
def test_board_option_errors_are_one_line(capsys, argv, message):
    code, _, err = run(capsys, *argv)
    assert code == 2 and message in one_error_line(err)
