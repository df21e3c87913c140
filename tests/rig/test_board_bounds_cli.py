"""Where a board is connected, the host takes the board's bounds from its Info, not from a copy:
host play refuses more waypoints than Info.waypoint_capacity for a standalone playback, host
boot-trajectory store a dwell or rest above Info.max_dwell_ms and more passes than
Info.max_loops, each in one line (exit 2) before anything moves or is written."""
from pathlib import Path

from fake_board import answer, fake_board, typed_answer  # noqa: F401 (fake_board: fixture)
from host.cli import main
from host.rig import rig_pb2

CAPACITY = 4  # a smaller board than the Due: the CLI must take its word


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err):
    lines = err.splitlines()
    assert len(lines) == 1, err
    return lines[0]


def small_board(request):
    if request.WhichOneof("body") == "get_info":
        return [answer(request, info=rig_pb2.Info(
            protocol_version=2, board_id="small", channel_count=3, max_digit=[82] * 3,
            link_timeout_ms=2000, waypoint_capacity=CAPACITY, max_dwell_ms=3_600_000,
            max_loops=100_000, model_origin=rig_pb2.MODEL_COMPILED_IN))]
    return [typed_answer(request)]


def targets_csv(path: Path, count: int) -> Path:
    path.write_text("x,y,z\n" + "".join(f"{k},0,-185\n" for k in range(count)))
    return path


def test_play_takes_the_waypoint_capacity_from_the_board(fake_board, tmp_path, capsys):
    board = fake_board(small_board)
    targets = targets_csv(tmp_path / "targets.csv", CAPACITY + 1)
    code, _, err = run(capsys, "play", targets, "--mode", "standalone", "--port", board.path,
                       "--out", tmp_path / "run", "--tracker", "sim")
    assert code == 2 and one_error_line(err) == (
        f"error: {targets}: {CAPACITY + 1} waypoints; the board holds at most {CAPACITY} "
        "(Info.waypoint_capacity; play it --mode streamed, or split it)")
    assert not (tmp_path / "run").exists()
    assert not {"load_trajectory", "set_digits", "set_target", "play"} & set(board.bodies())


def test_store_takes_the_dwell_rest_and_loops_bounds_from_the_board(start_rig, tmp_path, capsys):
    rig = start_rig(store=tmp_path / "flash.bin", connect=False)
    before = (tmp_path / "flash.bin").read_bytes()
    circle = ["circle", "--centre", "0", "0", "-185", "--radius", "30", "--spacing", "15"]
    for flags, message in ((["--dwell-ms", "3600001"], "dwell 3600001 ms; the board takes at most "
                            "3600000 (Info.max_dwell_ms)"),
                           (["--loops", "100001"], "loops 100001; the board takes at most 100000 "
                            "(Info.max_loops)")):
        code, _, err = run(capsys, "boot-trajectory", "store", *circle, *flags,
                           "--port", rig.due.pty_path)
        assert code == 2 and one_error_line(err) == f"error: circle: {message}"
    assert (tmp_path / "flash.bin").read_bytes() == before  # nothing was stored
    assert all(set(latch.codes) == {0} for latch in rig.tap.latches())  # no valve moved
