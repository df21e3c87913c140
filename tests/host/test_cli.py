import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from host.cli import main
from host.data import load_dataset
from host.model_file import load_model
from host.sim import PneumaticModule

COMMANDS = ["simulate", "train", "fk", "ik", "trajectory", "study", "demo"]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli")
    data, model = folder / "data.csv", folder / "model.json"
    assert main(["simulate", "module", "--levels", "7", "--noise", "0.3", "--seed", "1",
                 "--out", str(data)]) == 0
    assert main(["train", str(data), "--clusters", "1", "--order", "3", "--out", str(model)]) == 0
    return folder, data, model


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0
    assert "usage: host " + command in capsys.readouterr().out


def test_console_script_is_installed():
    # The script pip installs beside the interpreter running the tests (the project venv): a
    # fresh machine has no `host` on its PATH until the venv is activated.
    script = Path(sys.executable).with_name("host")
    assert script.is_file(), f"{script}: the host console script is not installed (pip install -e .)"
    done = subprocess.run([script, "--help"], capture_output=True, text=True)
    assert done.returncode == 0 and all(c in done.stdout for c in COMMANDS)


def test_simulate_grid_and_random(tmp_path, capsys):
    code, out, _ = run(capsys, "simulate", "bha", "--plan", "random", "--samples", "50",
                       "--noise-94-within", "6", "--seed", "3", "--out", tmp_path / "b.csv")
    assert code == 0 and "noise sigma 3.19 mm" in out
    ds = load_dataset(tmp_path / "b.csv")
    assert ds.inputs.shape == (50, 3) and ds.inputs.min() >= 100 and ds.inputs.max() <= 300
    assert ds.input_unit == "mm" and (tmp_path / "b.csv").read_text().startswith("# units: mm\n")
    assert main(["simulate", "module", "--levels", "3", "--out", str(tmp_path / "m.csv")]) == 0
    ds = load_dataset(tmp_path / "m.csv")
    assert len(ds) == 27 and ds.input_unit == "digits" and ds.inputs.max() == 82
    np.testing.assert_allclose(ds.outputs, PneumaticModule().tip(ds.inputs))  # no noise asked


def test_train_prints_validation_errors_in_mm_and_pa(trained, capsys):
    folder, data, _ = trained
    code, out, _ = run(capsys, "train", data, "--clusters", "2", "--order", "2", "--seed", "4",
                       "--out", folder / "m2.json")
    assert code == 0
    assert "validation (103 samples): forward" in out and " mm, inverse " in out and " Pa" in out
    est, meta = load_model(folder / "m2.json")
    assert est.n_clusters == 2 and meta["input_unit"] == "digits"
    assert meta["input_low"] == [0, 0, 0] and meta["input_high"] == [82, 82, 82]


def test_trajectory_ik_fk_round_trip(trained, tmp_path, capsys):
    _, _, model = trained
    targets, inputs, raw, reached = (tmp_path / n for n in ("t.csv", "u.csv", "r.csv", "f.csv"))
    assert run(capsys, "trajectory", "circle", "--centre", 0, 0, -185, "--radius", 30,
               "--rotation-x", 10, "--out", targets)[0] == 0
    assert targets.read_text().splitlines()[0] == "x,y,z"
    code, out, _ = run(capsys, "ik", model, targets, "--out", inputs)
    assert code == 0 and "integer set-points (digits)" in out
    lines = inputs.read_text().splitlines()
    assert lines[0] == "u0,u1,u2,outside" and len(lines) == 48
    rows = np.array([[int(v) for v in l.split(",")] for l in lines[1:]])  # integers, no decimals
    digits = rows[:, :3]
    assert digits.min() >= 0 and digits.max() <= 82 and not rows[:, 3].any()
    assert run(capsys, "ik", model, targets, "--raw", "--out", raw)[0] == 0
    floats = np.loadtxt(raw, delimiter=",", skiprows=1)[:, :3]
    np.testing.assert_array_equal(np.clip(np.round(floats), 0, 82), digits)
    assert run(capsys, "fk", model, inputs, "--out", reached)[0] == 0
    predicted = np.loadtxt(reached, delimiter=",", skiprows=1)
    circle = np.loadtxt(targets, delimiter=",", skiprows=1)
    assert np.mean(np.linalg.norm(predicted - circle, axis=1)) < 3.0


def test_study_writes_tables_and_plots(trained, tmp_path, capsys):
    _, data, _ = trained
    code, out, _ = run(capsys, "study", data, "--clusters", "1,2", "--orders", "1-2", "--splits", "2",
                       "--n-jobs", "1", "--no-progress", "--out", tmp_path / "s")
    assert code == 0 and "Pick (normalised combined criterion" in out
    for name in ("study.csv", "study.md", "error_vs_order.png", "criterion.png"):
        assert (tmp_path / "s" / name).stat().st_size > 0
    assert (tmp_path / "s" / "study.csv").read_text().count("\n") == 5


def test_quick_demo_runs_the_whole_loop_and_measures_it(tmp_path, capsys):
    # The reduced demo: data, study, model, board image, upload to the virtual Due, the three
    # trajectories played standalone (the board inverts) and streamed (the host does), measured
    # by the simulated tracker (0.7 mm noise, averaged over each dwell's settled end). Measured:
    # 1.25-1.55 mm on both sides (one cubic cluster from 700 grid samples).
    code, out, _ = run(capsys, "demo", "--quick", "--n-jobs", "1", "--no-progress", "--out", tmp_path)
    assert code == 0
    (folder,) = list(tmp_path.iterdir())
    summary = json.loads((folder / "run.json").read_text())
    assert summary["seed"] == 0 and summary["model_id"] and "numpy" in summary["versions"]
    for name in ("data.csv", "model.json", "points.csv", "report.md", "line.png", "circle.png",
                 "lemniscate.png", "firmware_model/compiled_in_model.cpp"):
        assert (folder / name).stat().st_size > 0, name
    assert summary["model_id"] in (folder / "firmware_model/compiled_in_model.cpp").read_text()
    for name in ("line", "circle", "lemniscate"):
        board, host = summary["trajectories"][f"{name} standalone"], summary["trajectories"][f"{name} streamed"]
        # a point whose settled end the host missed (a loaded machine) is flagged, not averaged
        assert board["points"] == host["points"] and board["flagged"] <= 0.1 * board["points"]
        assert board["mean_mm"] < 2.2 and host["mean_mm"] < 2.2, (name, board, host)
        assert abs(board["mean_mm"] - host["mean_mm"]) < 0.5
    report = (folder / "report.md").read_text()
    assert "| on board (standalone) |" in report and "| host (streamed) |" in report
    assert f"report: {folder / 'report.md'}" in out


BAD = [
    (["simulate", "arm", "--out", "x.csv"], "argument robot: invalid choice: 'arm'"),
    (["simulate", "bha", "--levels", "1", "--out", "x.csv"], "levels must be an integer >= 2"),
    (["simulate", "module", "--levels", "1000", "--out", "x.csv"],
     "argument --levels: 1000 levels give 1000000000 samples, at most 1000000"),
    (["simulate", "bha", "--noise", "-1", "--out", "x.csv"], "argument --noise: '-1' must be a number >= 0"),
    (["simulate", "bha", "--noise", "1", "--noise-94-within", "6", "--out", "x.csv"],
     "not allowed with argument --noise"),
    (["simulate", "bha", "--out", "{tmp}/missing/x.csv"], "output folder {tmp}/missing does not exist"),
    (["simulate", "bha"], "the following arguments are required: --out"),
    (["train", "{tmp}/none.csv", "--out", "m.json"], "{tmp}/none.csv: file not found"),
    (["train", "{data}", "--clusters", "500", "--out", "{tmp}/m.json"],
     "{data}: 343 sample(s), the 0.7 training split holds 240; 500 cluster(s) of order 3 need at "
     "least 10000 training samples (k_min, eq. 2.41); give at least 14285 samples at --train-fraction 0.7"),
    (["train", "{data}", "--clusters", "20000", "--out", "m.json"],
     "argument --clusters: '20000' must be an integer from 1 to 10000"),
    (["train", "{data}", "--order", "15", "--out", "m.json"],
     "argument --order: '15' must be an integer from 1 to 14"),
    (["train", "{data}", "--seed", "-1", "--out", "m.json"],
     "argument --seed: '-1' must be an integer from 0 to 2147483647"),
    (["train", "{data}", "--out", "{data}"], "{data}: --out would overwrite the input file {data}"),
    (["train", "{data}", "--input-units", "volts", "--out", "m.json"],
     "argument --input-units: invalid choice: 'volts'"),
    (["train", "{data}", "--train-fraction", "1.5", "--out", "m.json"], "'1.5' must be between 0 and 1"),
    (["train", "{bad_data}", "--out", "m.json"], "{bad_data}, line 3: column 'y': 'oops' is not a number"),
    (["train", "{data}", "--out", "{tmp}/missing/m.json"], "output folder {tmp}/missing does not exist"),
    (["fk", "{model}", "{two_inputs}", "--out", "o.csv"], "{two_inputs}: 2 input columns, the model takes 3"),
    (["fk", "{tmp}/none.json", "{data}", "--out", "o.csv"], "none.json: model file not found"),
    (["fk", "{data}", "{data}", "--out", "o.csv"], "corrupt model file"),
    (["fk", "{model}", "{targets}", "--out", "o.csv"], "{targets}, line 1: no actuator input columns (expected u0, u1, ...)"),
    (["fk", "{model}", "{bad_inputs}", "--out", "o.csv"], "{bad_inputs}, line 3: column 'u1': 'abc' is not a number"),
    (["ik", "{model}", "{bad_inputs}", "--out", "o.csv"], "{bad_inputs}, line 1: no tip coordinate columns (expected x,y,z or x0,y0,z0,...)"),
    (["ik", "{model}", "{empty}", "--out", "o.csv"], "{empty}, line 1: empty file: no header line"),
    (["trajectory", "circle", "--radius", "3", "--out", "t.csv"], "needs --centre X Y Z and --radius R"),
    (["trajectory", "line", "--start", "0", "0", "0", "--out", "t.csv"], "needs --start X Y Z and --direction"),
    (["trajectory", "circle", "--centre", "0", "0", "0", "--radius", "-2", "--out", "t.csv"],
     "argument --radius: '-2' must be a positive number"),
    (["study", "{data}", "--clusters", "0", "--out", "s"], "'0' must contain integers from 1 to 10000"),
    (["study", "{data}", "--orders", "3-1", "--out", "s"], "'3-1': range 3-1 is empty"),
    (["study", "{data}", "--splits", "5000", "--out", "s"], "argument --splits: '5000' must be an integer from 1 to 1000"),
    (["study", "{data}", "--orders", "a-b", "--out", "s"], "'a-b' is not a list like 1-6 or 1,2,4"),
    ([], "the following arguments are required: command"),
]


@pytest.mark.parametrize("argv, message", BAD)
def test_bad_input_is_one_clear_line_and_exit_2(argv, message, trained, tmp_path, capsys):
    _, data, model = trained
    files = {"tmp": tmp_path, "data": data, "model": model, "targets": tmp_path / "t.csv",
             "bad_inputs": tmp_path / "bad_u.csv", "bad_data": tmp_path / "bad_d.csv",
             "empty": tmp_path / "empty.csv", "two_inputs": tmp_path / "two.csv"}
    files["two_inputs"].write_text("u0,u1\n1,2\n")
    files["targets"].write_text("x,y,z\n1,2,3\n")
    files["bad_inputs"].write_text("u0,u1,u2\n1,2,3\n4,abc,6\n")
    files["bad_data"].write_text("u0,u1,u2,x,y,z\n1,2,3,4,5,6\n1,2,3,4,oops,6\n")
    files["empty"].write_text("")
    code, out, err = run(capsys, *[a.format(**files) for a in argv])
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("error: ")
    assert message.format(**files) in err
    assert "Traceback" not in err


# ------------------------------------------------------------------ bad input, tried as a new user
# One test per row of the table; each failed before the fix.

def in_pa(text):
    """Some figure of the text is given in Pa."""
    import re

    return re.search(r"\d Pa\b", text) is not None


def one_error_line(code, err, *fragments):
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in err, err


@pytest.fixture
def no_work(monkeypatch):
    """Fails the test if a command starts fitting, studying or simulating."""
    import host.learn.estimator
    import host.study

    def refuse(*args, **kwargs):
        raise AssertionError("the work started before the bad input was refused")

    monkeypatch.setattr(host.learn.estimator.LocalPolynomialKinematics, "fit", refuse)
    monkeypatch.setattr(host.study, "run_study", refuse)
    monkeypatch.setattr("host.sim.SimulatedTracker.measure", refuse)
    monkeypatch.setattr("host.pipeline.run_demo", refuse)


def test_byte_order_mark_of_a_spreadsheet_csv_is_ignored(trained, tmp_path, capsys):
    _, data, _ = trained
    with_bom = tmp_path / "excel.csv"
    with_bom.write_bytes(b"\xef\xbb\xbf" + data.read_bytes())
    code, out, err = run(capsys, "train", with_bom, "--out", tmp_path / "m.json")
    assert code == 0, err
    assert " Pa" in out  # the '# units: digits' line behind the mark is still read
    assert load_model(tmp_path / "m.json")[1]["input_unit"] == "digits"


def test_too_few_rows_names_the_file_and_its_sample_count(tmp_path, capsys):
    small = tmp_path / "small.csv"
    assert main(["simulate", "module", "--levels", "2", "--out", str(small)]) == 0  # 8 rows
    code, _, err = run(capsys, "train", small, "--clusters", "2", "--order", "1",
                       "--out", tmp_path / "m.json")
    one_error_line(code, err, f"{small}: 8 sample(s), the 0.7 training split holds 6; 2 cluster(s) "
                   "of order 1 need at least 8 training samples (k_min, eq. 2.41); "
                   "give at least 11 samples at --train-fraction 0.7")
    code, _, err = run(capsys, "train", small, "--order", "2", "--train-fraction", "1",
                       "--out", tmp_path / "m.json")
    one_error_line(code, err, f"{small}: 8 sample(s), all of them train; 1 cluster(s) of order 2 "
                   "need at least 10 training samples")


@pytest.mark.parametrize("argv, message", [
    (["simulate", "module", "--out", "{tmp}"], "{tmp}: --out is a folder; give a file name"),
    (["train", "{data}", "--out", "{tmp}"], "{tmp}: --out is a folder; give a file name"),
    (["fk", "{model}", "{data}", "--out", "{tmp}"], "{tmp}: --out is a folder; give a file name"),
    (["ik", "{model}", "{data}", "--out", "{tmp}"], "{tmp}: --out is a folder; give a file name"),
    (["trajectory", "circle", "--centre", "0", "0", "-185", "--radius", "30", "--out", "{tmp}"],
     "{tmp}: --out is a folder; give a file name"),
    (["train", "{data}", "--out", "{data}/m.json"], "{data}/m.json: {data} is not a folder"),
    (["study", "{data}", "--out", "{data}"], "{data}: --out is an existing file; give a folder"),
    (["study", "{data}", "--out", "{data}/sub/study"], "{data} is a file, so --out cannot be created"),
    (["study", "{data}", "--out", "{tmp}"], "{tmp}/study.csv: is a folder"),
    (["demo", "--out", "{data}"], "{data}: --out is an existing file; give a folder"),
])
def test_every_output_path_is_checked_before_the_work_starts(argv, message, trained, tmp_path,
                                                             capsys, no_work):
    _, data, model = trained
    (tmp_path / "study.csv").mkdir()  # only the study writes into tmp_path itself
    files = {"tmp": tmp_path, "data": data, "model": model}
    code, _, err = run(capsys, *[a.format(**files) for a in argv])
    one_error_line(code, err, message.format(**files))


def test_unwritable_output_folder_is_refused_before_the_work(trained, tmp_path, capsys, no_work):
    # Tried, not asked: os.access says yes to root (CI runs as root) even where nobody may
    # write, so /proc, where a study used to fail only after it had run, is the test.
    _, data, _ = trained
    code, _, err = run(capsys, "train", data, "--out", "/proc/self/m.json")
    one_error_line(code, err, "/proc/self/m.json: --out: cannot write in /proc/self")
    code, _, err = run(capsys, "study", data, "--out", "/proc/x")
    one_error_line(code, err, "/proc/x: --out: cannot create the folder")
    code, _, err = run(capsys, "simulate", "module", "--out", "/dev/full")
    one_error_line(code, err, "/dev/full: --out is not a regular file (a device or a pipe)")


@pytest.mark.parametrize("argv, message", [
    (["circle", "--centre", "0", "0", "-185", "--radius", "40", "--spacing", "1e-9"],
     "host trajectory circle: argument --spacing: spacing 1e-09 mm gives 2.513e+11 points, more "
     "than the 10000 a trajectory may hold"),
    (["line", "--start", "0", "0", "0", "--direction", "1", "0", "0", "--spacing", "1e-4"],
     "host trajectory line: argument --spacing: spacing 0.0001 mm gives 10001 points"),
    (["lemniscate", "--centre", "0", "0", "0", "--radius", "1e308", "--spacing", "1"],
     "argument --spacing: spacing 1 mm gives inf points"),
    (["circle", "--centre", "0", "0", "-185", "--radius", "40", "--rotation-x", "nan"],
     "argument --rotation-x: 'nan' is not a finite number"),
    (["circle", "--centre", "0", "inf", "-185", "--radius", "40"],
     "argument --centre: 'inf' is not a finite number"),
    (["line", "--start", "0", "0", "0", "--direction", "0", "0", "0"],
     "host trajectory line: argument --direction: direction must not be zero"),
])
def test_trajectory_parameters_without_a_sensible_trajectory_are_refused(argv, message, tmp_path,
                                                                          capsys):
    code, _, err = run(capsys, "trajectory", *argv, "--out", tmp_path / "t.csv")
    one_error_line(code, err, message)
    assert not (tmp_path / "t.csv").exists()


def test_fk_far_outside_the_trained_range_warns_with_the_count_of_clamped_rows(trained, tmp_path,
                                                                               capsys):
    _, _, model = trained
    inputs = tmp_path / "far.csv"
    inputs.write_text("# units: digits\nu0,u1,u2\n10,20,30\n250,250,0\n0,0,255\n40,41,42\n")
    code, out, err = run(capsys, "fk", model, inputs, "--out", tmp_path / "tips.csv")
    assert code == 0
    assert err == ("warning: 2 of 4 predicted tips were clamped to the trained output range "
                   "(eq. 2.31, output_clamp 'bounds'); 2 input row(s) lie outside the trained "
                   "inputs\n")
    assert "wrote 4 tip positions" in out
    inside = tmp_path / "inside.csv"
    inside.write_text("u0,u1,u2\n10,20,30\n40,41,42\n")
    code, _, err = run(capsys, "fk", model, inside, "--out", tmp_path / "tips.csv")
    assert code == 0 and err == ""


def test_ik_far_outside_the_trained_workspace_warns_and_flags_the_rows(trained, tmp_path, capsys):
    _, _, model = trained
    targets = tmp_path / "far.csv"
    targets.write_text("x,y,z\n0,0,-185\n1000,1000,1000\n10,5,-190\n-900,0,-185\n")
    code, out, err = run(capsys, "ik", model, targets, "--out", tmp_path / "u.csv")
    assert code == 0  # it used to write 82,0,82 without a word
    assert err.startswith("warning: 2 of 4 targets lie outside the trained workspace") and \
        "column outside flags them" in err and err.count("\n") == 1
    flags = [line.split(",")[-1] for line in (tmp_path / "u.csv").read_text().splitlines()]
    assert flags == ["outside", "0", "1", "0", "1"]
    targets.write_text("x,y,z\n0,0,-185\n-1e30,0,0\n")
    code, _, err = run(capsys, "ik", model, targets, "--out", tmp_path / "v.csv")
    one_error_line(code, err, f"{targets}, line 3: column 'x': '-1e30' is beyond +-1e+06")
    assert not (tmp_path / "v.csv").exists()


def test_a_huge_number_in_any_numeric_column_is_refused_before_any_work(trained, tmp_path, capsys):
    data = tmp_path / "data.csv"
    data.write_text("u0,u1,u2,x,y,z\n" + "".join(f"{i},{i},{i},1,2,-150\n" for i in range(40))
                    + "3,3,3,1e308,2,-150\n")
    for argv in (["train", data, "--out", tmp_path / "m.json"],
                 ["study", data, "--out", tmp_path / "study"]):
        code, _, err = run(capsys, *argv)  # train used to hang in numpy's pinv
        one_error_line(code, err, f"{data}, line 42: column 'x': '1e308' is beyond +-1e+06 "
                       "(inputs and mm: a typo or a unit error?)")
    assert not (tmp_path / "m.json").exists() and not (tmp_path / "study").exists()
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("digit,bar\n0,0\n41,1e200\n82,0.5\n")
    code, _, err = run(capsys, "calibrate", pairs, "--out", tmp_path / "rig.json")
    one_error_line(code, err, f"{pairs}, line 3: bar '1e200' is beyond +-1e+06")
    code, _, err = run(capsys, "simulate", "module", "--noise", "1e308", "--out", tmp_path / "d.csv")
    one_error_line(code, err, "argument --noise: '1e308' mm is above the 1000 mm a simulated "
                   "tracker takes")  # an OverflowError traceback before


def test_only_the_validations_errors_become_exit_2_a_bug_keeps_its_traceback(monkeypatch, capsys):
    import host.cli.learning
    from host.data import DataError

    def bug(args):
        raise ValueError("operands could not be broadcast together")  # e.g. from numpy

    def refusal(args):
        raise DataError("data.csv", 3, "column 'x': 'a' is not a number")

    argv = ["trajectory", "line", "--start", "0", "0", "0", "--direction", "1", "0", "0",
            "--out", os.devnull]
    monkeypatch.setattr(host.cli.learning, "cmd_trajectory", bug)
    with pytest.raises(ValueError, match="broadcast"):
        main(argv)
    monkeypatch.setattr(host.cli.learning, "cmd_trajectory", refusal)
    assert main(argv) == 2
    assert capsys.readouterr().err == "error: data.csv, line 3: column 'x': 'a' is not a number\n"


def test_fk_refuses_inputs_in_another_unit_than_the_model(trained, tmp_path, capsys):
    _, _, model = trained
    steps = tmp_path / "steps.csv"
    steps.write_text("# units: steps\nu0,u1,u2\n10,20,30\n")
    code, _, err = run(capsys, "fk", model, steps, "--out", tmp_path / "tips.csv")
    one_error_line(code, err, f"{steps}: the inputs are steps ('# units:' line), the model "
                   f"{model} was trained on digits")


def test_study_where_no_combination_can_be_fitted_exits_2_before_the_work(trained, tmp_path,
                                                                           capsys, no_work):
    _, data, _ = trained
    code, _, err = run(capsys, "study", data, "--clusters", "20,40", "--orders", "3",
                       "--out", tmp_path / "s")
    one_error_line(code, err, f"{data}: 343 samples hold 240 per 0.7 training split: no "
                   "combination can be fitted; the smallest, 20 cluster(s) of order 3, needs 400 "
                   "training samples (k_min, eq. 2.41) (--clusters 20,40, --orders 3)")
    assert not (tmp_path / "s").exists()


def test_study_whose_clusters_never_form_exits_2_with_the_tables_written(tmp_path, capsys):
    # 20 samples: 18 packed together and 2 far away. The two clusters of order 1 need 4 training
    # samples each, which 14 training samples would allow, but k-means always puts the far pair
    # (or fewer) on its own: no draw forms.
    rng = np.random.default_rng(0)
    inputs = np.vstack([rng.uniform(0, 5, (18, 3)), [[80, 80, 80], [81, 80, 80]]])
    rows = "\n".join(",".join(f"{v:.3f}" for v in row) + f",{row[0]},{row[1]},{row[2]}"
                     for row in inputs)
    data = tmp_path / "lopsided.csv"
    data.write_text("u0,u1,u2,x,y,z\n" + rows + "\n")
    code, out, err = run(capsys, "study", data, "--clusters", "2", "--orders", "1", "--splits", "2",
                         "--n-jobs", "1", "--no-progress", "--out", tmp_path / "s")
    one_error_line(code, err, f"{data}: no combination could be fitted on every split (the reasons "
                   f"are in {tmp_path / 's' / 'study.md'})")
    assert "clusters cannot be formed" in (tmp_path / "s" / "study.md").read_text()


@pytest.mark.parametrize("argv, message", [
    (["--n-jobs", "0"], "argument --n-jobs: 0 workers cannot run anything"),
    (["--clusters", "1-20000000"], "argument --clusters: '1-20000000' must contain integers from 1 to 10000"),
    (["--orders", "1-15"], "argument --orders: '1-15' must contain integers from 1 to 14"),
])
def test_study_worker_count_and_huge_ranges_are_refused_at_once(argv, message, trained, tmp_path,
                                                                 capsys, no_work):
    import time

    _, data, _ = trained
    start = time.perf_counter()
    code, _, err = run(capsys, "study", data, *argv, "--out", tmp_path / "s")
    one_error_line(code, err, message)
    assert time.perf_counter() - start < 1.0  # the range is checked before it is expanded


def test_demo_worker_count_zero_is_refused(capsys, no_work, tmp_path):
    code, _, err = run(capsys, "demo", "--n-jobs", "0", "--out", tmp_path)
    one_error_line(code, err, "argument --n-jobs: 0 workers cannot run anything")


def _motor_step_data(folder, units_line, steps_max=399, name="steps.csv"):
    """Motor-step inputs (whole numbers, not valve digits) of the synthetic robot."""
    from synthetic_robot import bending_tip

    steps = np.random.default_rng(3).integers(0, steps_max + 1, size=(200, 3))
    tips = bending_tip(steps * 255 / steps_max)
    path = folder / name
    rows = "\n".join(",".join(str(v) for v in u) + "," + ",".join(repr(float(v)) for v in s)
                     for u, s in zip(steps, tips))
    path.write_text(units_line + "u0,u1,u2,x,y,z\n" + rows + "\n")
    return path


def test_motor_steps_are_reported_in_steps_never_in_pa(tmp_path, capsys):
    data = _motor_step_data(tmp_path, "# units: steps\n")
    code, out, _ = run(capsys, "train", data, "--out", tmp_path / "m.json")
    assert code == 0 and " steps" in out.split("inverse")[1] and not in_pa(out)
    assert load_model(tmp_path / "m.json")[1]["input_unit"] == "steps"
    targets = tmp_path / "t.csv"
    targets.write_text("x,y,z\n1,2,140\n-3,4,150\n")
    code, out, _ = run(capsys, "ik", tmp_path / "m.json", targets, "--out", tmp_path / "u.csv")
    assert code == 0 and "integer set-points (steps)" in out
    assert all(v.isdigit() for line in (tmp_path / "u.csv").read_text().splitlines()[1:]
               for v in line.split(","))
    code, out, _ = run(capsys, "study", data, "--clusters", "1", "--orders", "1,2", "--splits", "1",
                       "--n-jobs", "1", "--no-progress", "--out", tmp_path / "s")
    assert code == 0 and "inverse val [steps]" in out and "[Pa]" not in out


def test_whole_numbers_without_a_unit_are_input_units_not_pa(tmp_path, capsys):
    data = _motor_step_data(tmp_path, "")
    code, out, _ = run(capsys, "train", data, "--out", tmp_path / "m.json")
    assert code == 0 and " input units" in out and not in_pa(out)
    assert "note: the inputs are whole numbers but nothing says what they are" in out
    code, _, err = run(capsys, "train", data, "--input-units", "digits", "--out", tmp_path / "d.json")
    one_error_line(code, err, "is not a valve digit (whole number 0-255), but the inputs are digits "
                   "(--input-units digits)")  # 0..399
    digits = _motor_step_data(tmp_path, "", steps_max=255, name="digits.csv")
    code, out, _ = run(capsys, "train", digits, "--input-units", "digits", "--out", tmp_path / "d.json")
    assert code == 0 and " digits = " in out and in_pa(out)  # the flag says what the file does not
    targets = tmp_path / "t.csv"
    targets.write_text("x,y,z\n1,2,140\n")
    code, out, _ = run(capsys, "ik", tmp_path / "m.json", targets, "--out", tmp_path / "u.csv")
    assert code == 0 and "inputs (input units)" in out and "--input-units digits" in out
    assert "." in (tmp_path / "u.csv").read_text().splitlines()[1]  # floats: nothing says integers
    code, out, _ = run(capsys, "ik", tmp_path / "m.json", targets, "--input-units", "steps",
                       "--out", tmp_path / "u.csv")
    assert code == 0 and "integer set-points (steps)" in out


def test_three_level_length_grid_is_not_reported_in_pa(tmp_path, capsys):
    # 100/200/300 mm: whole numbers, which the old rule called valve digits
    data = tmp_path / "bha.csv"
    assert main(["simulate", "bha", "--levels", "3", "--out", str(data)]) == 0
    text = data.read_text()
    for header, unit in (("# units: mm\n", "mm"), ("", "input units")):
        data.write_text(text.replace("# units: mm\n", header))
        code, out, _ = run(capsys, "train", data, "--order", "1", "--train-fraction", "1",
                           "--out", tmp_path / "m.json")
        assert code == 0 and not in_pa(out)
        targets = tmp_path / "t.csv"
        targets.write_text("x,y,z\n0,0,400\n")
        code, out, _ = run(capsys, "ik", tmp_path / "m.json", targets, "--out", tmp_path / "u.csv")
        assert code == 0 and f"inputs ({unit})" in out


@pytest.mark.parametrize("units_line, flag, message", [
    ("# units: digits\n", [], "line 3: column 'u0': 12.5 is not a valve digit (whole number 0-255), "
     "but the inputs are digits ('# units: digits' on line 1)"),
    ("", ["--input-units", "steps"], "line 2: column 'u0': 12.5 is not a whole number, but the "
     "inputs are steps (--input-units steps)"),
    ("# units: volts\n", [], "line 1: units 'volts' is not one of digits, steps, mm"),
    ("# units: digits\n# Units: mm\n", [], "line 2: units 'mm' contradicts 'units: digits' on line 1"),
])
def test_inputs_that_do_not_fit_their_declared_unit_are_refused(units_line, flag, message,
                                                                tmp_path, capsys):
    data = tmp_path / "d.csv"
    data.write_text(units_line + "u0,u1,u2,x,y,z\n12.5,3,4,1,2,3\n" + "1,2,3,4,5,6\n" * 30)
    code, _, err = run(capsys, "train", data, *flag, "--out", tmp_path / "m.json")
    one_error_line(code, err, f"{data}, {message}")


def test_train_fraction_1_trains_on_every_sample(trained, tmp_path, capsys):
    _, data, _ = trained
    code, out, _ = run(capsys, "train", data, "--train-fraction", "1", "--out", tmp_path / "all.json")
    assert code == 0
    assert "trained on all 343 samples (--train-fraction 1): no validation errors" in out
    assert "validation (" not in out
    est, meta = load_model(tmp_path / "all.json")
    assert meta["n_train"] == 343 and meta["validation_forward_mm"] is None
    ds = load_dataset(data)
    assert est.scaling_.input_min.tolist() == ds.inputs.min(axis=0).tolist()
    assert sum(c.n_samples for c in est.clusters_) == 343
    code, _, err = run(capsys, "study", data, "--train-fraction", "1", "--out", tmp_path / "s")
    one_error_line(code, err, "argument --train-fraction: '1' must be between 0 and 1")
