"""`host characterize` on simulated runs, and the `host plan` commands that make them."""
import re

import numpy as np
import pytest

from host.characterize import characterize, load_run, repeatability
from host.cli import main
from host.data import DataError, save_dataset
from host.plans import characterization_plan, load_plan, save_plan
from host.sim.acquisition import simulate_run
from host.sim.memory import calibrated_memory_module

FIGURES = ("elongation", "bending_one_chamber", "bending_two_chambers", "workspace", "repeatability")
PLAN_COMMANDS = ["grid", "random", "repeatability", "characterization", "review", "simulate"]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def thesis_run(tmp_path_factory):
    """The whole of section 4.2.2 (patterns, 8000-sample workspace, 9 x 20 repeatability) on the
    memoryless module with 0.7 mm tracker noise, made with the commands a user would run."""
    folder = tmp_path_factory.mktemp("run")
    assert main(["plan", "characterization", "--seed", "1", "--out", str(folder / "plan.csv")]) == 0
    assert main(["plan", "simulate", str(folder / "plan.csv"), "--no-progress",
                 "--out", str(folder / "data.csv")]) == 0
    return folder


def test_characterize_makes_every_figure_and_the_summary(thesis_run, capsys):
    out_dir = thesis_run / "report"
    code, out, err = run(capsys, "characterize", thesis_run, "--out", out_dir)
    assert code == 0, err
    for name in FIGURES:
        png = out_dir / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    summary = (out_dir / "summary.md").read_text()
    for section in ("Elongation", "Bending, one chamber", "Bending, two adjacent chambers",
                    "Reachable workspace", "Repeatability"):
        assert f"## {section}" in summary
    assert "Not in this run" not in summary and "tip frame: base" in summary
    assert "0.480 | 48044" in summary  # digit 82 in bar and Pa (eq. 4.1)
    # the workspace ranges are printed and plausible against the thesis' 25.1 x 25.5 x 13.2 cm
    ranges = [float(v) for v in re.search(r"workspace ranges x ([\d.]+), y ([\d.]+), z ([\d.]+) mm", out).groups()]
    assert 220 < ranges[0] < 280 and 220 < ranges[1] < 280 and 110 < ranges[2] < 150
    assert "from 8000 samples of the workspace grid" in out
    # memoryless module: repeat visits differ by the averaged tracker noise only
    bound = float(re.search(r"94 % within ([\d.]+) mm", out).group(1))
    assert bound < 1.0 and "100.0 % within 6 mm" in out


def test_characterize_on_the_module_with_memory_reports_its_repeatability(tmp_path, capsys):
    plan = characterization_plan([82] * 3, levels=6, workspace_levels=4, repeat_points=9, visits=20, seed=2)
    data = simulate_run(plan, calibrated_memory_module(), noise_sigma_mm=0.7, seed=2)
    save_dataset(data, tmp_path / "data.csv")
    result = characterize(load_run(tmp_path / "data.csv"), tmp_path / "out", echo=lambda line: None)
    stats = result["repeatability"]
    assert stats["points"] == 9 and stats["visits"] == 180
    assert 3.0 < stats["bound_94_mm"] < 9.0 and stats["max_mm"] > stats["bound_94_mm"]
    # bending one chamber lifts the tip and moves it sideways, as in Fig. 4.16
    final = np.array(result["bending_one_chamber"]["chamber0"])
    assert np.hypot(final[0], final[1]) > 80 and final[2] > 20


def test_a_run_without_some_parts_says_so(tmp_path):
    plan = characterization_plan([82] * 3, levels=4, workspace_levels=0, repeat_points=0)
    save_dataset(simulate_run(plan, seed=0), tmp_path / "data.csv")
    result = characterize(load_run(tmp_path), tmp_path / "out", echo=lambda line: None)
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "repeatability" not in result and summary.count("Not in this run.") == 1
    assert "From every sample (no grid in this run)." in summary


def test_repeatability_statistic():
    positions = np.array([[0, 0, 0], [2, 0, 0], [10, 10, 10], [10, 10, 14], [5, 5, 5.0]])
    pattern = ["repeat-0", "repeat-0", "repeat-1", "repeat-1", "random"]
    stats = repeatability(positions, pattern)
    np.testing.assert_allclose(np.sort(stats.deviations_mm), [1, 1, 2, 2])
    assert stats.max_mm == 2 and stats.fraction_within(1.5) == 0.5
    with pytest.raises(ValueError, match="no repeatability point"):
        repeatability(positions[:1], ["repeat-0"])


def test_characterize_refuses_a_data_set_without_tags(tmp_path, capsys):
    (tmp_path / "plain.csv").write_text("u0,u1,u2,x,y,z\n0,0,0,0,0,-150\n")
    code, _, err = run(capsys, "characterize", tmp_path / "plain.csv")
    assert code == 2 and "no 'pattern' column" in err and err.count("\n") == 1
    code, _, err = run(capsys, "characterize", tmp_path)
    assert code == 2 and "run folder without data.csv" in err
    with pytest.raises(DataError):
        load_run(tmp_path / "missing.csv")


@pytest.mark.parametrize("command", PLAN_COMMANDS)
def test_every_plan_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["plan", command, "--help"])
    assert exit_info.value.code == 0 and f"usage: host plan {command}" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["plan", "calibrate", "register", "characterize"])
def test_every_group_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0 and f"usage: host {command}" in capsys.readouterr().out


def test_plan_grid_prints_the_review_and_writes_the_file(tmp_path, capsys):
    code, out, _ = run(capsys, "plan", "grid", "--out", tmp_path / "grid.csv")
    assert code == 0 and "8000 samples x 5 s = 11 h 7 min" in out
    assert len(load_plan(tmp_path / "grid.csv")) == 8000
    code, out, _ = run(capsys, "plan", "review", tmp_path / "grid.csv")
    assert code == 0 and "8000 samples x 5 s = 11 h 7 min" in out and "grid   8000" in out


def test_plan_defaults_follow_the_actuator_and_per_channel_limits(tmp_path, capsys):
    code, out, _ = run(capsys, "plan", "random", "--actuator", "mckibben", "--samples", "100",
                       "--out", tmp_path / "r.csv")
    assert code == 0 and "100 samples x 2 s = 3 min 20 s" in out and "limits 117 117 117" in out
    code, out, _ = run(capsys, "plan", "grid", "--levels", "3", "2", "--limits", "82", "41",
                       "--channels", "2", "--out", tmp_path / "g.csv")
    assert code == 0
    plan = load_plan(tmp_path / "g.csv")
    assert plan.n_channels == 2 and plan.digits.max(axis=0).tolist() == [82, 41] and len(plan) == 6
    code, out, _ = run(capsys, "plan", "repeatability", "--point", "10", "20", "30", "--visits", "3",
                       "--out", tmp_path / "rep.csv")
    assert code == 0 and "6 samples" in out
    np.testing.assert_array_equal(load_plan(tmp_path / "rep.csv").digits[1], [10, 20, 30])


@pytest.mark.parametrize("argv, message", [
    (["plan", "grid", "--limits", "82", "82", "--channels", "3"],
     "--limits 82 82: 2 values for 3 channels (--channels); give one, or one per channel"),
    # it used to make a 2-channel plan without saying so
    (["plan", "grid", "--levels", "4", "--limits", "10", "20"],
     "--limits 10 20: 2 values for 3 channels (the default rig settings); give one, or one per "
     "channel (--channels N for another count)"),
    (["plan", "grid", "--levels", "4", "--channels", "20"], "'20' must be an integer from 1 to 8"),
    (["plan", "grid", "--levels", "200", "--channels", "8"],
     "200 x 200 x 200 x 200 x 200 x 200 x 200 x 200 grid levels on 8 channels give "
     "2,560,000,000,000,000,000 steps; a plan holds at most 1,000,000"),
    (["plan", "random", "--samples", "1000000000"],
     "1,000,000,000 random samples give 1,000,000,000 steps; a plan holds at most 1,000,000"),
    (["plan", "repeatability", "--random-levels", "100", "--channels", "8"],
     "steps; a plan holds at most 1,000,000"),
    (["plan", "grid", "--levels", "3", "3"], "--levels: 2 counts for 3 channels"),
    (["plan", "grid", "--limits", "0"], "a limit must be at least 1"),
    (["plan", "grid", "--levels", "30", "--limits", "10"], "do not fit as distinct integers"),
    (["plan", "repeatability", "--point", "10", "20"], "--point 10 20: 2 digits for 3 channels"),
    (["plan", "characterization", "--workspace-levels", "1"], "--workspace-levels: 0 (no workspace grid) or at least 2"),
    (["plan", "random", "--settings", "missing.json"], "missing.json: settings file not found"),
])
def test_bad_plan_input_is_one_line_exit_2(tmp_path, capsys, argv, message):
    code, _, err = run(capsys, *argv, "--out", tmp_path / "p.csv")
    assert code == 2 and message in err and err.count("\n") == 1
    assert not (tmp_path / "p.csv").exists()


def test_simulate_with_memory_and_a_bad_plan_file(tmp_path, capsys):
    plan = characterization_plan([82] * 3, levels=3, workspace_levels=0, repeat_points=2, visits=3, seed=0)
    save_plan(plan, tmp_path / "plan.csv")
    code, out, _ = run(capsys, "plan", "simulate", tmp_path / "plan.csv", "--memory", "--no-progress",
                       "--out", tmp_path / "data.csv")
    assert code == 0 and "calibrated hysteresis and creep" in out
    assert "simulated robot: module-memory" in (tmp_path / "data.csv").read_text()
    (tmp_path / "bad.csv").write_text("u0,u1\n1,2\n")
    code, _, err = run(capsys, "plan", "simulate", tmp_path / "bad.csv", "--out", tmp_path / "d2.csv")
    assert code == 2 and "bad.csv, line 1: not a plan file" in err


def test_simulate_refuses_a_plan_for_another_channel_count(tmp_path, capsys):
    assert main(["plan", "grid", "--channels", "2", "--levels", "3", "--out", str(tmp_path / "g.csv")]) == 0
    capsys.readouterr()
    code, _, err = run(capsys, "plan", "simulate", tmp_path / "g.csv", "--out", tmp_path / "d.csv")
    assert code == 2 and "2 channels, the simulated robot has 3 inputs" in err
