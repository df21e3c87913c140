"""`host boot-trajectory show|clear|store` and `host play stored` as a user runs them, on virtual
Dues that keep their flash in a --store file: a plain trajectory and a learned-trajectory file
stored, shown by show and by host info, a learned one never replaced without --replace, the
stored one played from point 0 into a run folder (a power-up playback stopped first), and every
bad input one line with exit code 2 before anything moves."""
import csv
import json
from types import SimpleNamespace

import numpy as np
import pytest

from host.cli import main
from host.learned_trajectory import LearnedTrajectory

CIRCLE = ["circle", "--centre", "0", "0", "-185", "--radius", "30", "--spacing", "15"]  # 13 points
INFO = SimpleNamespace(board_id="virtual-due", firmware_version="0.1.0", protocol_version=2,
                       max_digit=[82, 82, 82])


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err):
    lines = err.splitlines()
    assert len(lines) == 1, err
    return lines[0]


def learned_file(path, points=16, channels=3, **changes):
    angles = np.linspace(0, 2 * np.pi, points, endpoint=False)
    targets = np.c_[30 * np.cos(angles), 15 * np.sin(2 * angles), np.full(points, -185.0)]
    digits = (np.arange(points)[:, None] * 3 + np.arange(channels) * 7) % 80
    info = SimpleNamespace(**{**vars(INFO), "max_digit": [82] * channels})
    fields = dict(name="lemniscate", targets=targets, digits=digits, dwell_ms=2000, rest_s=1.0,
                  model_id="ab" * 16, pass_errors_mm=[[3.0, 5.0], [1.2, 2.0], [1.5, 2.6]],
                  kept_pass=2, info=info)
    fields.update(changes)
    return LearnedTrajectory.from_learning(**fields).save(path)


@pytest.fixture
def store(tmp_path):
    return tmp_path / "flash.bin"


def test_a_plain_trajectory_is_stored_and_show_and_info_report_it(store, capsys, virtual_due_binary):
    code, out, _ = run(capsys, "boot-trajectory", "store", *CIRCLE, "--dwell-ms", "1500",
                       "--rest-s", "2", "--boot", "--virtual", "--store", store)
    assert code == 0, out
    assert out.splitlines() == [
        "stored circle: 13 points",
        "stored trajectory: circle, 13 points, dwell 1500 ms, rest 2 s, 1 loop(s); played "
        "standalone after every reset (the board stores up to 256 points)"]
    code, out, _ = run(capsys, "boot-trajectory", "show", "--virtual", "--store", store, "--json")
    assert json.loads(out) == {"persistent_storage": True, "stored_capacity": 256, "boot_trajectory": {
        "kind": "targets", "shape": "circle", "name": "circle", "point_count": 13,
        "dwell_ms": 1500, "loops": 1, "rest_ms": 2000, "plays_at_power_up": True, "learned": None}}
    code, out, _ = run(capsys, "info", "--virtual", "--store", store)
    assert code == 0 and ("stored trajectory: circle, 13 points, dwell 1500 ms, rest 2 s, 1 loop(s); "
                          "played standalone after every reset (capacity 256 points)") in out
    code, out, _ = run(capsys, "status", "--virtual")  # no store: nothing kept
    assert "stored        none: the board reports no persistent storage" in out
    code, out, _ = run(capsys, "boot-trajectory", "clear", "--virtual", "--store", store)
    assert code == 0 and out.splitlines() == ["stored trajectory removed",
                                              "stored trajectory: none stored (the board stores up "
                                              "to 256 points)"]


def test_a_learned_file_is_stored_with_what_the_learning_recorded_and_kept(store, tmp_path, capsys,
                                                                           virtual_due_binary):
    path = learned_file(tmp_path / "learned_trajectory.json")
    code, out, _ = run(capsys, "boot-trajectory", "store", path, "--virtual", "--store", store)
    assert code == 0, out
    assert out.splitlines()[-1] == (
        "stored trajectory: 'lemniscate': learned digits, 16 points, dwell 2000 ms, rest 1 s, "
        "1 loop(s); learned with model abababababababababababababababab in 3 pass(es), kept "
        "pass 2: 1.20 mm mean, 2.00 max; not played at power-up (host play stored plays it) "
        "(the board stores up to 256 points)")
    code, out, _ = run(capsys, "boot-trajectory", "show", "--virtual", "--store", store, "--json")
    record = json.loads(out)["boot_trajectory"]
    assert record["kind"] == "digits" and record["point_count"] == 16 and record["rest_ms"] == 1000
    assert record["learned"] == {"model_id": "ab" * 16, "passes": 3, "kept_pass": 2,
                                 "error_mean_mm": 1.2, "error_max_mm": 2.0}

    # Never replaced by accident: a plain trajectory, another learned file, refused in one line.
    before = store.read_bytes()
    for source in (CIRCLE, [learned_file(tmp_path / "other.json", name="other")]):
        code, _, err = run(capsys, "boot-trajectory", "store", *source, "--virtual", "--store", store)
        assert code == 2 and "the board stores a learned trajectory ('lemniscate': learned digits" \
            in one_error_line(err) and one_error_line(err).endswith("give --replace to overwrite it")
    assert store.read_bytes() == before
    code, out, _ = run(capsys, "boot-trajectory", "store", tmp_path / "other.json", "--replace",
                       "--name", "second", "--boot", "--virtual", "--store", store)
    assert code == 0 and "'second': learned digits" in out and "played standalone after every reset" in out


def test_play_stored_stops_the_power_up_playback_and_writes_the_run_folder(store, tmp_path, capsys,
                                                                           virtual_due_binary):
    path = learned_file(tmp_path / "learned.json")
    learned = LearnedTrajectory.load(path)
    learned.digits[5] = [82, 82, 82]  # at the limits: played, not clamped
    learned.save(path)
    assert run(capsys, "boot-trajectory", "store", path, "--boot", "--virtual", "--store", store)[0] == 0
    run_folder = tmp_path / "run"
    code, out, err = run(capsys, "play", "stored", "--virtual", "--store", store, "--time-scale", "50",
                         "--out", run_folder)
    assert code == 0, err
    assert "stopped the playback running on the board (the stored trajectory, point 0 of 16) and " \
           "vented" in out  # the virtual Due started it at power-up
    assert "the board rests 1 board s vented before point 0" in out
    assert sorted(p.name for p in run_folder.iterdir()) == ["lemniscate.png", "points.csv",
                                                             "report.md", "run.json"]
    with open(run_folder / "points.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["index"]) for r in rows] == list(range(16))  # from point 0, every point
    assert all(r["mode"] == "standalone" and r["trajectory"] == "lemniscate" for r in rows)
    for row, target, digits in zip(rows, learned.targets, learned.digits):
        assert [int(row[f"u{c}"]) for c in range(3)] == digits.tolist()
        assert np.allclose([float(row[a]) for a in ("tx", "ty", "tz")], target, atol=1e-4)
        assert row["clamped"] == "0" and row["predicted_error_mm"] == ""
        assert row["status"] == "ok" and float(row["error_mm"]) >= 0
    record = json.loads((run_folder / "run.json").read_text())
    assert record["trajectory"] == "stored" and record["stored"]["kind"] == "digits"
    assert record["results"]["lemniscate standalone"]["measured"] == 16
    report = (run_folder / "report.md").read_text()
    assert report.startswith("# Stored trajectory playback: lemniscate")
    assert "learned with model abababababababababababababababab in 3 pass(es)" in report


def test_a_stored_trajectory_plays_clamped_to_the_limits_of_now(store, tmp_path, capsys,
                                                                 virtual_due_binary):
    path = learned_file(tmp_path / "learned.json", points=4)
    assert run(capsys, "boot-trajectory", "store", path, "--virtual", "--store", store)[0] == 0
    # A board whose limits are lower than the learning's: points above them are clamped, flagged.
    from host.rig.client import RigClient
    from host.rig.virtual_due import VirtualDue
    with VirtualDue(store=store, max_runtime_s=60) as due:
        with RigClient(due.pty_path, timeout=2.0) as client:
            client.set_limits([5, 5, 5])
            client.start_heartbeat()
            client.drain_telemetry()
            client.play_stored()
            reached = []
            while len(reached) < 4:
                event = client.next_telemetry(10.0)
                if event.WhichOneof("event") == "point_reached":
                    reached.append(event.point_reached)
    learned = LearnedTrajectory.load(path)
    for point, digits in zip(reached, learned.digits):
        assert list(point.digits) == np.minimum(digits, 5).tolist()
        assert point.clamped == bool(np.any(digits > 5))
    assert any(point.clamped for point in reached)


@pytest.mark.parametrize("argv, message", [
    (["boot-trajectory", "show", "circle"], "boot-trajectory show: circle only goes with store"),
    (["boot-trajectory", "clear", "--boot"], "boot-trajectory clear: --boot only goes with store"),
    (["boot-trajectory", "show", "--radius", "3"], "boot-trajectory show: --radius only goes with store"),
    (["boot-trajectory", "store"], "boot-trajectory store: give TRAJECTORY"),
    (["boot-trajectory", "store", "circle", "--centre", "0", "0", "-185"],
     "host boot-trajectory store circle: needs --centre X Y Z and --radius R"),
    (["boot-trajectory", "store", "nothing.csv"], "nothing.csv: not a trajectory shape"),
    (["boot-trajectory", "store", "circle", "--rest-s", "4000"], "above the board's 3600 s"),
    (["play", "stored", "--mode", "both"], "play stored: the board plays its stored trajectory "
                                           "standalone; --mode both does not apply"),
    (["play", "stored", "--model", "m.json"], "play stored: plays what the board stores; --model"),
    (["play", "stored", "--dwell-ms", "100"], "play stored: --dwell-ms does not apply"),
    (["play", "stored", "--centre", "0", "0", "0"], "play stored: --centre does not apply"),
    (["play", "stored", "--dry-run"], "play stored: --dry-run does not apply"),
])
def test_bad_options_are_one_line_before_any_board_is_opened(argv, message, tmp_path, capsys):
    code, _, err = run(capsys, *argv, "--port", tmp_path / "no-such-port",
                       *(["--out", tmp_path / "run"] if argv[0] == "play" else []))
    assert code == 2 and message in one_error_line(err)
    assert not (tmp_path / "run").exists()


def test_what_the_board_cannot_take_is_one_line_and_nothing_moves(store, tmp_path, capsys,
                                                                 virtual_due_binary):
    code, _, err = run(capsys, "play", "stored", "--virtual", "--store", store, "--out", tmp_path / "run")
    assert code == 2 and one_error_line(err) == (
        "error: play stored: the board stores no trajectory (host boot-trajectory store, or host "
        "learn-trajectory, stores one)")
    assert not (tmp_path / "run").exists()
    before = store.read_bytes()
    too_long = learned_file(tmp_path / "long.json", points=300)
    code, _, err = run(capsys, "boot-trajectory", "store", too_long, "--virtual", "--store", store)
    assert code == 2 and one_error_line(err) == (
        f"error: {too_long}: 300 points; the board stores at most 256 (Info.stored_capacity)")
    two = learned_file(tmp_path / "two.json", channels=2)
    code, _, err = run(capsys, "boot-trajectory", "store", two, "--virtual", "--store", store)
    assert code == 2 and one_error_line(err) == (
        f"error: {two}: learned for 2 channels; the board has 3")
    learned = learned_file(tmp_path / "learned.json")
    code, _, err = run(capsys, "boot-trajectory", "store", learned, "--dwell-ms", "100",
                       "--virtual", "--store", store)
    assert code == 2 and "a learned trajectory keeps the dwell and rest it was learned with; " \
        "--dwell-ms does not apply" in one_error_line(err)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**json.loads(learned.read_text()), "dwell_ms": -5}))
    code, _, err = run(capsys, "boot-trajectory", "store", bad, "--virtual", "--store", store)
    assert code == 2 and one_error_line(err) == (
        f"error: {bad}: dwell_ms: must be an integer 1-3600000 (board ms), got -5")
    waypoints = tmp_path / "targets.csv"
    waypoints.write_text("x,y,z\n" + "".join(f"{k},0,-185\n" for k in range(257)))
    code, _, err = run(capsys, "boot-trajectory", "store", waypoints, "--virtual", "--store", store)
    assert code == 2 and "257 points; the board stores at most 256" in one_error_line(err)
    assert store.read_bytes() == before  # nothing was written
    code, _, err = run(capsys, "boot-trajectory", "store", *CIRCLE, "--virtual")
    assert code == 2 and one_error_line(err) == (
        "error: circle: the board reports no persistent storage (start the virtual Due with "
        "--store FILE)")


def test_play_stored_on_a_faulted_board_is_refused_before_anything_moves(start_rig, tmp_path, capsys):
    store = tmp_path / "flash.bin"
    rig = start_rig(store=store)
    rig.client.load_trajectory("circle", centre=(0, 0, -185), radius=20, dwell_ms=1000)
    rig.client.store_trajectory(boot=True)
    rig.client.close()
    rig.due.stop()
    faulted = start_rig(store=store, connect=False, extra_args=["--watchdog-reset"])
    code, _, err = run(capsys, "play", "stored", "--port", faulted.due.pty_path, "--out", tmp_path / "run")
    assert code == 2 and one_error_line(err) == (
        "error: play stored: the board is faulted (FAULT_WATCHDOG): host clear-fault first")
    assert not (tmp_path / "run").exists()
    assert all(latch.codes == (0,) * 8 for latch in faulted.tap.latches())  # nothing moved
