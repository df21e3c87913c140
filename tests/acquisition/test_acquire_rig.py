"""`host acquire` against a standing simulated rig the test owns (the virtual Due, a simulated
robot on its DAC outputs, the tracker served on a socket): SIGKILL at a random sample and resume,
Ctrl-C, a lost link, refused resumes, flagged samples, the external tracker's command log, the
registration, and the export `host train` reads. The DAC tap shows whether and how the valves
were vented."""
import json
import random
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from build_required import missing

from host.cli import main
from host.data import load_dataset
from host.plans import grid_plan, save_plan
from host.rig import rig_pb2
from host.rig.client import RigClient
from host.rig.virtual_due import VirtualDueNotBuilt, find_binary
from host.simulated_rig import SimulatedRig
from host.tracking.remote import TrackerServer

TIME_SCALE = 100          # a 5 s dwell takes 50 ms, its settled last second 10 ms
LINK_TIMEOUT_MS = 25000   # what a session leases instead of the board's 2000 ms at this scale (250 ms real)
CLI = "import sys; from host.cli import main; sys.exit(main())"


@pytest.fixture(scope="module")
def virtual_due_binary():
    try:
        return find_binary()
    except VirtualDueNotBuilt as error:
        missing(str(error))


@dataclass
class StandingRig:
    sim: SimulatedRig
    server: TrackerServer
    socket: Path

    @property
    def port(self):
        return self.sim.port

    @property
    def tracker(self):
        return f"rig:{self.socket}"

    def latches(self):
        return self.sim._tap.latches()  # the rig's DAC tap: every latch with its board time

    def wait_for_vent(self, after, timeout=5.0):
        """The first all-zero latch at index >= after, and the latch before it."""
        vent = self.sim._tap.wait_for(lambda latch: not any(latch.codes[:3]), timeout, after=after)
        latches = self.latches()
        return vent, latches[latches.index(vent) - 1]


@pytest.fixture
def standing_rig(virtual_due_binary, tmp_path):
    started = []

    def start(robot=None, name="rig", **options):
        sim = SimulatedRig(robot, time_scale=TIME_SCALE, binary=virtual_due_binary,
                           max_runtime_s=60, **options)
        sim.start()
        socket_path = tmp_path / f"{name}.tracker"
        rig = StandingRig(sim, TrackerServer(sim.tracker, socket_path), socket_path)
        started.append(rig)
        return rig

    yield start
    for rig in started:
        rig.server.close()
        rig.sim.close()


def write_plan(path, levels=3):
    save_plan(grid_plan([82, 82, 82], levels), path)
    return path


def acquire(plan, run, rig, *extra):
    return ["acquire", str(plan), "--out", str(run), "--port", rig.port, "--time-scale",
            str(TIME_SCALE), "--tracker", rig.tracker, "--no-progress", *extra]


def resume(run, rig, *extra):
    return ["acquire", "--resume", str(run), "--port", rig.port, "--time-scale", str(TIME_SCALE),
            "--tracker", rig.tracker, "--no-progress", *extra]


def stored(run):
    """Samples committed so far, read as another process would (the run is in WAL mode)."""
    if not Path(run).exists():
        return 0
    db = sqlite3.connect(run, timeout=5)
    try:
        return db.execute("SELECT count(*) FROM samples").fetchone()[0]
    except sqlite3.OperationalError:  # the tables are being created
        return 0
    finally:
        db.close()


def wait_for(condition, process=None, timeout=20.0):
    deadline = time.monotonic() + timeout
    while not condition():
        if process is not None and process.poll() is not None:
            raise AssertionError(f"the acquisition exited early ({process.returncode}): "
                                 f"{process.stderr.read()}")
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.002)


def child(args):
    return subprocess.Popen([sys.executable, "-c", CLI, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def export(run, out, *extra):
    assert main(["acquire-export", str(run), "--out", str(out), *extra]) == 0
    return load_dataset(out)


def sessions(run):
    db = sqlite3.connect(run)
    try:
        return [dict(zip(("session", "end", "details"), (s, e, json.loads(d)))) for s, e, d in
                db.execute("SELECT session, end_reason, details FROM sessions ORDER BY session")]
    finally:
        db.close()


def assert_every_step_once(dataset, plan_steps):
    steps = dataset.extra["step"].astype(int)
    assert sorted(steps.tolist()) == list(range(plan_steps)), "a planned sample is missing or repeated"
    expected = grid_plan([82, 82, 82], round(plan_steps ** (1 / 3))).digits
    np.testing.assert_array_equal(dataset.inputs, expected[steps])


# ----------------------------------------------------------------------------- acceptance
def test_sigkill_at_a_random_sample_then_resume_stores_every_planned_sample_once(standing_rig,
                                                                                 tmp_path, capsys):
    rig = standing_rig()
    plan, run = write_plan(tmp_path / "plan.csv"), tmp_path / "run.db"
    kill_at = random.Random().randint(2, 24)
    process = child(acquire(plan, run, rig))
    try:
        wait_for(lambda: stored(run) >= kill_at, process)
        seen = len(rig.latches())
        process.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        process.wait(5)
    finally:
        process.kill()
    at_kill = stored(run)
    assert at_kill >= kill_at, f"kill at sample {kill_at}"
    # the killed host cannot vent: the board does, after its link timeout (leased: 250 ms real)
    vent, before = rig.wait_for_vent(after=seen - 1)
    assert any(before.codes[:3]), f"kill at sample {kill_at}: the valves were not set"
    # (the latch is stamped a board tick or so after the request that caused it arrived)
    assert vent.board_ms - before.board_ms >= LINK_TIMEOUT_MS - 10
    assert time.monotonic() - killed < 2.0
    with RigClient(rig.port, time_scale=TIME_SCALE) as client:
        status = client.status()
        assert status.link_lost and list(status.digits) == [0, 0, 0]
        # the lease ended with the link loss: the next host finds the configured 2000 ms
        assert not status.link_timeout_leased and status.link_timeout_ms == 2000
        assert status.lease_end == rig_pb2.LEASE_END_LINK_LOSS

    assert main(resume(run, rig)) == 0
    out = capsys.readouterr().out
    assert f"resuming {run} at {at_kill} of 27 samples" in out and "run complete" in out
    # kept flagged too: a loaded machine may read too few readings for some; not the point here
    data = export(run, tmp_path / "data.csv", "--keep-flagged")
    assert_every_step_once(data, 27)
    first, second = sessions(run)
    assert first["end"].startswith("did not stop cleanly (killed, crash or power cut)")
    assert second["end"] == "completed; vented by the host: digits 0 0 0"
    session = data.extra["session"].astype(int)
    # the sample cut short by the kill was taken again, in the second session
    assert np.all(session[data.extra["step"] < at_kill] == 1)
    assert np.all(session[data.extra["step"] >= at_kill] == 2)


def test_ctrl_c_vents_from_the_host_and_the_run_resumes(standing_rig, tmp_path, capsys):
    rig = standing_rig()
    plan, run = write_plan(tmp_path / "plan.csv"), tmp_path / "run.db"
    process = child(acquire(plan, run, rig))
    try:
        wait_for(lambda: stored(run) >= 4, process)
        seen = len(rig.latches())
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=10)
    finally:
        process.kill()
    assert process.returncode == 130, stderr
    assert "interrupted (Ctrl-C)" in stderr and f"resume with: host acquire --resume {run}" in stderr
    vent, before = rig.wait_for_vent(after=seen - 1)
    # the host vented within the dwell under way, long before the board's link timeout could
    assert vent.board_ms - before.board_ms < 5000 + 1000
    assert sessions(run)[0]["end"] == "interrupted (Ctrl-C); vented by the host: digits 0 0 0"

    assert main(resume(run, rig)) == 0
    assert_every_step_once(export(run, tmp_path / "data.csv", "--keep-flagged"), 27)


def test_sigterm_stops_like_ctrl_c_and_the_progress_shows_the_time_left(standing_rig, tmp_path):
    rig = standing_rig()
    plan, run = write_plan(tmp_path / "plan.csv"), tmp_path / "run.db"
    process = child([a for a in acquire(plan, run, rig) if a != "--no-progress"])
    try:
        wait_for(lambda: stored(run) >= 2, process)
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=10)
    finally:
        process.kill()
    assert process.returncode == 143, stderr
    assert sessions(run)[0]["end"] == "terminated (SIGTERM); vented by the host: digits 0 0 0"
    assert "/27 [" in stderr and "rig time left" in stderr and "real)" in stderr  # the bar


def test_a_lost_link_stops_the_run_with_how_to_resume_and_it_resumes_on_a_new_board(
        standing_rig, tmp_path, capsys):
    first = standing_rig(name="first")
    plan, run = write_plan(tmp_path / "plan.csv"), tmp_path / "run.db"

    def unplug():  # the board goes away mid-run, as with a pulled USB cable
        wait_for(lambda: stored(run) >= 5)
        first.sim.virtual_due.stop()

    unplugging = threading.Thread(target=unplug)
    unplugging.start()
    code = main(acquire(plan, run, first))
    unplugging.join()
    assert code == 2
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and error.startswith("error: link to the board lost: ")
    assert f"resume with: host acquire --resume {run} --port {first.port}" in error
    lost_at = stored(run)
    assert 5 <= lost_at < 27
    assert sessions(run)[0]["end"].startswith("link to the board lost")

    second = standing_rig(name="second")  # replugged: a new port, a fresh plant at rest
    assert main(resume(run, second)) == 0
    assert_every_step_once(export(run, tmp_path / "data.csv", "--keep-flagged"), 27)


def test_a_resume_takes_the_runs_time_scale_and_the_printed_command_works(standing_rig, tmp_path,
                                                                          capsys):
    import shlex
    rig = standing_rig()
    plan, run = write_plan(tmp_path / "plan.csv"), tmp_path / "run.db"
    assert main(acquire(plan, run, rig, "--stop-after", "3")) == 0
    hint = capsys.readouterr().out.split("resume with: ")[1].strip()
    assert shlex.split(hint)[:4] == ["host", "acquire", "--resume", str(run)]
    assert main(shlex.split(hint)[1:] + ["--no-progress", "--stop-after", "3"]) == 0  # as printed
    capsys.readouterr()
    # no --time-scale: the run's 100, not the Due's 1 (which used to end in "the heartbeat
    # cannot keep up (lower --time-scale)")
    assert main(["acquire", "--resume", str(run), "--port", rig.port, "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert f"time scale {TIME_SCALE}, as the run recorded it" in out and "run complete" in out
    # a --time-scale the board's clock does not run at is named, with the one it runs at
    assert main(["acquire", str(plan), "--out", str(tmp_path / "other.db"), "--port", rig.port,
                 "--time-scale", "1", "--tracker", rig.tracker, "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --time-scale 1: the board's clock runs about ") and \
        "times real time" in err and err.count("\n") == 0, err
    measured = float(err.split("runs about ")[1].split()[0])
    assert TIME_SCALE / 3 <= measured <= TIME_SCALE * 3


def test_a_resume_refuses_another_plan_or_board_unless_told(standing_rig, tmp_path, capsys):
    rig = standing_rig()
    plan, run = write_plan(tmp_path / "plan.csv"), tmp_path / "run.db"
    assert main(acquire(plan, run, rig, "--stop-after", "3")) == 0
    assert "resume with: host acquire --resume" in capsys.readouterr().out
    original = plan.read_bytes()
    write_plan(plan, levels=2)
    assert main(resume(run, rig)) == 2
    assert "not the plan" in capsys.readouterr().err
    assert main(resume(run, rig, str(write_plan(tmp_path / "other.csv", levels=2)))) == 2
    assert "not the plan" in capsys.readouterr().err
    plan.write_bytes(original)

    other = standing_rig(name="other", extra_args=("--board-id", "bench-due"))
    assert main(resume(run, other)) == 2
    error = capsys.readouterr().err
    assert "the rig differs from the one the run recorded: board: board_id 'virtual-due' -> 'bench-due'" in error
    assert stored(run) == 3
    assert main(resume(run, other, "--accept-differences")) == 0
    assert sessions(run)[-1]["details"]["accepted_differences"] == [
        "board: board_id 'virtual-due' -> 'bench-due'"]
    assert main(resume(run, rig, "--dwell", "2")) == 2
    assert "a resumed run keeps the sampling it started with" in capsys.readouterr().err


# ----------------------------------------------------------------------------- flagged samples
def test_tracker_dropouts_flag_samples_which_the_export_leaves_out_and_lists(standing_rig,
                                                                            tmp_path, capsys):
    rig = standing_rig(dropout_probability=0.5)
    plan, run = write_plan(tmp_path / "plan.csv"), tmp_path / "run.db"
    assert main(acquire(plan, run, rig)) == 0
    data = export(run, tmp_path / "data.csv")
    printed = capsys.readouterr().out
    kept = export(run, tmp_path / "all.csv", "--keep-flagged")
    flagged = kept.extra["flagged"].astype(bool)
    assert 0 < flagged.sum() < 27, "dropouts at 0.5 should flag some samples, not all"
    assert len(data) == 27 - flagged.sum() and len(kept) == 27
    valid, readings = kept.extra["valid_readings"], kept.extra["readings"]
    needed = np.maximum(5, np.ceil(0.5 * readings))
    np.testing.assert_array_equal(flagged, valid < needed)
    listed = (tmp_path / "data.flagged.csv").read_text().splitlines()
    assert len(listed) == 1 + flagged.sum()
    assert all("too few valid readings" in line for line in listed[1:])
    assert f"{flagged.sum()} flagged left out" in printed
    assert set(data.extra["step"].astype(int)) == set(kept.extra["step"][~flagged].astype(int))


def test_a_window_too_short_for_the_tracker_flags_every_sample_and_keeps_what_it_read(
        standing_rig, tmp_path, capsys):
    rig = standing_rig()
    plan, run = write_plan(tmp_path / "plan.csv", levels=2), tmp_path / "run.db"
    assert main(acquire(plan, run, rig, "--window", "0.01")) == 0  # 0.1 ms real: one reading
    assert main(["acquire-export", str(run), "--out", str(tmp_path / "data.csv")]) == 0
    printed = capsys.readouterr().out
    assert "8 flagged left out" in printed and "warning: no sample is left" in printed
    assert len(load_dataset(tmp_path / "data.csv", min_rows=0)) == 0
    kept = export(run, tmp_path / "kept.csv", "--keep-flagged")
    assert len(kept) == 8 and np.all(kept.extra["flagged"] == 1)
    assert np.all(kept.extra["readings"] < 5)
    assert np.all(np.isnan(kept.extra["speed_mm_s"]))  # no drift from fewer than 3 readings


def test_settling_detection_times_out_and_flags_a_slow_plant(standing_rig, tmp_path):
    from host.sim.memory import PneumaticModuleWithMemory
    rig = standing_rig(PneumaticModuleWithMemory(settle_time_s=20.0), noise_mm=0.2)
    plan, run = write_plan(tmp_path / "plan.csv", levels=2), tmp_path / "run.db"
    assert main(acquire(plan, run, rig, "--settle", "1", "--settle-timeout", "6", "--dwell", "2")) == 0
    data = export(run, tmp_path / "data.csv", "--keep-flagged")
    reasons = {int(line.split(",")[0]): line for line in
               (tmp_path / "data.flagged.csv").read_text().splitlines()[1:]}
    duration = dict(zip(data.extra["step"].astype(int), data.extra["duration_s"]))
    assert 0 not in reasons and duration[0] < 6  # at rest from the start: settled
    assert set(reasons) == set(range(1, 8))      # every step that moves the slow bellows
    assert all("not settled within 6 s" in line for line in reasons.values())
    assert all(5.9 < duration[step] < 6.5 for step in reasons)


# ----------------------------------------------------------------------------- external tracker
def test_an_external_tracker_gets_a_command_log_per_session_for_import_c3d(standing_rig, tmp_path,
                                                                           capsys):
    from host.tracking.c3d import read_command_log
    rig = standing_rig()
    plan, run = write_plan(tmp_path / "plan.csv"), tmp_path / "run.db"
    base = ["--port", rig.port, "--time-scale", str(TIME_SCALE), "--tracker", "external",
            "--no-progress"]
    started = time.time() - 10.0
    stamp = time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(started)) + f"{started % 1:.3f}"[1:]
    assert main(["acquire", str(plan), "--out", str(run), *base, "--capture-start", stamp,
                 "--stop-after", "10"]) == 0
    assert main(["acquire", "--resume", str(run), *base, "--capture-start", "now"]) == 0
    logs = [read_command_log(tmp_path / f"run.commands-{n}.csv") for n in (1, 2)]
    assert logs[0].steps.tolist() == list(range(10)) and logs[1].steps.tolist() == list(range(10, 27))
    digits = grid_plan([82, 82, 82], 3).digits
    np.testing.assert_array_equal(np.vstack([log.inputs for log in logs]), digits)
    assert 10.0 <= logs[0].times_s[0] < 11.0       # from the capture start given
    assert 0.0 <= logs[1].times_s[0] < 1.0         # the second capture started at the resume
    dwell_real = 5.0 / TIME_SCALE
    assert np.all(np.diff(logs[0].times_s) > dwell_real * 0.95)
    assert main(["acquire-export", str(run), "--out", str(tmp_path / "data.csv")]) == 2
    assert "host import-c3d" in capsys.readouterr().err


# ----------------------------------------------------------------------------- export and metadata
def test_the_export_trains_and_carries_the_metadata_and_the_registered_frame(standing_rig,
                                                                            tmp_path, capsys):
    from host.registration import Registration, dataset_frame
    from host.rig_settings import default_settings, save_settings
    rig = standing_rig()
    rotation = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    registration = Registration(rotation, np.array([5.0, 0, 300]), "simulated", "base", 0.3, 4,
                                "2024-01-01T00:00:00Z")
    settings = tmp_path / "rig.json"
    save_settings(default_settings().with_changes(registration=registration.to_dict()), settings)
    plan, run = write_plan(tmp_path / "plan.csv"), tmp_path / "run.db"
    # one reading is enough here: the test machine's load decides how many fit in 10 ms real
    assert main(acquire(plan, run, rig, "--settings", str(settings), "--min-readings", "1")) == 0

    base = export(run, tmp_path / "base.csv")
    raw = export(run, tmp_path / "raw.csv", "--tracker-frame")
    assert dataset_frame(base) == "base" and dataset_frame(raw) == "simulated"
    np.testing.assert_allclose(base.outputs, registration.apply(raw.outputs))
    assert base.input_unit == "digits"
    comments = "\n".join(base.comments)
    for needed in ("plan: grid", "sha256", "robot: the standing simulated rig's robot",
                   "plan limits 82 82 82", "board: virtual-due, firmware", "protocol 2",
                   f"tracker: {rig.tracker} (frame simulated)", "sampling: fixed dwell 5 s",
                   "registered from simulated"):
        assert needed in comments, needed
    assert list(base.extra)[:4] == ["step", "pattern", "level", "visit"]

    capsys.readouterr()
    assert main(["acquire-status", str(run), "--json"]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["complete"] and status["samples"] == 27 and status["flagged"] == 0
    import hashlib
    assert status["plan"]["sha256"] == hashlib.sha256(plan.read_bytes()).hexdigest()
    assert status["plan"]["seed"] is None and status["frame"] == "base"  # a product grid: no seed
    details = status["sessions"][0]["details"]
    assert details["link_timeout_found_ms"] == 2000 and details["link_timeout_ms"] == LINK_TIMEOUT_MS
    with RigClient(rig.port, time_scale=TIME_SCALE) as client:
        assert client.info().link_timeout_ms == 2000  # put back after the run

    assert main(["train", str(tmp_path / "base.csv"), "--clusters", "1", "--order", "2",
                 "--out", str(tmp_path / "model.json")]) == 0
    assert "validation (8 samples): forward" in capsys.readouterr().out  # 27 - round(0.7 x 27)

    other = tmp_path / "other.json"
    save_settings(default_settings().with_changes(
        registration=Registration(rotation, np.zeros(3), "aurora", "base").to_dict()), other)
    assert main(acquire(plan, tmp_path / "run2.db", rig, "--settings", str(other))) == 2
    assert "--from-frame simulated" in capsys.readouterr().err


def test_virtual_rig_in_process_and_bad_input(virtual_due_binary, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("RIG_VIRTUAL_DUE", str(virtual_due_binary))
    plan, run = write_plan(tmp_path / "plan.csv", levels=2), tmp_path / "run.db"
    virtual = ["--virtual", "--time-scale", str(TIME_SCALE), "--no-progress"]
    assert main(["acquire", str(plan), "--out", str(run), *virtual, "--stop-after", "3",
                 "--noise", "0"]) == 0
    printed = capsys.readouterr().out
    assert "resume with: host acquire --resume" in printed and "--noise 0" in printed
    assert main(["acquire", "--resume", str(run), *virtual, "--noise", "0"]) == 0
    printed = capsys.readouterr().out
    assert "a fresh simulated rig: the simulated robot restarts from rest" in printed
    assert_every_step_once(export(run, tmp_path / "data.csv", "--keep-flagged"), 8)
    assert main(["acquire", "--resume", str(run), *virtual]) == 0
    assert "nothing to resume" in capsys.readouterr().out

    mckibben = tmp_path / "mckibben.csv"
    save_plan(grid_plan([117, 117, 117], 2), mckibben)
    for args, message in (
            (["acquire", str(mckibben), "--out", str(tmp_path / "x.db"), *virtual],
             "step 1 sets channel 2 to 117, above the board's limit 82: raise it with host set-limits"),
            (["acquire", str(plan), *virtual], "--out RUN is required"),
            (["acquire", str(plan), "--out", str(run), *virtual], "exists; continue that run with --resume"),
            (["acquire", str(plan), "--out", str(tmp_path / "x.db"), "--port", "/dev/null",
              "--tracker", "external", "--settle", "1"], "--settle: settling is detected"),
            (["acquire", str(plan), "--out", str(tmp_path / "x.db"), *virtual, "--window", "9"],
             "longer than the dwell"),
            (["acquire-export", str(plan), "--out", str(tmp_path / "d.csv")], "not an acquisition run"),
            (["acquire", "--resume", str(tmp_path / "none.db"), *virtual], "run file not found")):
        assert main(args) == 2, args
        error = capsys.readouterr().err.strip()
        assert error.count("\n") == 0 and message in error, (args, error)
    assert not (tmp_path / "x.db").exists()


def test_a_board_that_would_refuse_or_change_the_digits_is_refused_before_anything_moves():
    from host.acquisition import BoardRefused, check_board_ready
    from host.rig import rig_pb2
    plan = grid_plan([82, 82, 82], 2)
    info = rig_pb2.Info(channel_count=3, max_digit=[82, 82, 82])
    check_board_ready(plan, info, rig_pb2.Status())
    for board, status, message in (
            (info, rig_pb2.Status(fault=rig_pb2.FAULT_ESTOP), "latched fault state FAULT_ESTOP"),
            (info, rig_pb2.Status(playback=rig_pb2.PLAYBACK_PAUSED), "paused in a trajectory"),
            (rig_pb2.Info(channel_count=2, max_digit=[82, 82]), rig_pb2.Status(),
             "3 channels, the board has 2"),
            (rig_pb2.Info(channel_count=3, max_digit=[82, 60, 82]), rig_pb2.Status(),
             "step 2 sets channel 1 to 82, above the board's limit 60")):
        with pytest.raises(BoardRefused, match=message):
            check_board_ready(plan, board, status)
