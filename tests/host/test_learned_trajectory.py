"""The learned-trajectory file (host.learned_trajectory): what a learning run maps onto it, that
it round-trips exactly, is written atomically, and that every field that is wrong is refused in
one line naming the file and the field."""
import json
from types import SimpleNamespace

import numpy as np
import pytest

from host.learned_trajectory import (FORMAT, LearnedTrajectory, LearnedTrajectoryError,
                                     is_learned_trajectory_file)

INFO = SimpleNamespace(board_id="virtual-due", firmware_version="0.1.0", protocol_version=2,
                       max_digit=[82, 82, 82])
MODEL_ID = "0123456789abcdef0123456789abcdef"


def learned(**changes):
    rng = np.random.default_rng(0)
    n = 12
    fields = dict(name="lemniscate", targets=rng.normal(0, 20, (n, 3)) + [0, 0, -185],
                  digits=rng.integers(0, 83, (n, 3)).astype(float), dwell_ms=5000, rest_s=60.0,
                  model_id=MODEL_ID, pass_errors_mm=[[3.5, 6.0], [1.4, 2.8], [1.6, 3.1]],
                  kept_pass=2, info=INFO)
    fields.update(changes)
    return LearnedTrajectory.from_learning(**fields)


def test_a_learning_result_maps_onto_the_file_and_round_trips_exactly(tmp_path):
    t = learned()
    assert (t.points, t.channels, t.passes) == (12, 3, 3)
    assert (t.error_mean_mm, t.error_max_mm) == (1.4, 2.8)  # the kept pass's
    assert t.digits.dtype.kind == "i" and t.rest_ms == 60000
    assert t.max_digit == (82, 82, 82) and t.board_id == "virtual-due"
    path = t.save(tmp_path / "learned_trajectory.json")
    document = json.loads(path.read_text())
    assert document["format"] == FORMAT and document["version"] == 1 and document["kind"] == "digits"
    assert document["channels"] == 3 and document["passes"] == 3 and document["kept_pass"] == 2
    assert document["error_mean_mm"] == 1.4 and document["error_max_mm"] == 2.8
    assert document["board"] == {"board_id": "virtual-due", "firmware_version": "0.1.0",
                                 "protocol_version": 2, "max_digit": [82, 82, 82]}
    again = LearnedTrajectory.load(path)
    np.testing.assert_array_equal(again.targets, t.targets)  # bit for bit through JSON
    np.testing.assert_array_equal(again.digits, t.digits)
    np.testing.assert_array_equal(again.pass_errors_mm, t.pass_errors_mm)
    assert again.to_dict() == t.to_dict()
    assert is_learned_trajectory_file(path)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


def test_saving_replaces_the_file_whole(tmp_path, monkeypatch):
    path = learned().save(tmp_path / "learned.json")
    before = path.read_text()

    def fail(*_):
        raise OSError("disk full")
    monkeypatch.setattr("host.learned_trajectory.os.fsync", fail)
    with pytest.raises(OSError, match="disk full"):
        learned(name="other").save(path)
    assert path.read_text() == before  # the old file is intact
    assert [p.name for p in tmp_path.iterdir()] == ["learned.json"]


def document(**changes):
    d = learned().to_dict()
    for key, value in changes.items():
        if "." in key:
            outer, inner = key.split(".")
            d[outer][inner] = value
        elif value is KeyError:
            del d[key]
        else:
            d[key] = value
    return d


@pytest.mark.parametrize("changes, message", [
    ({"format": "softarm-model"}, "format: 'softarm-model', not a softarm-learned-trajectory file"),
    ({"version": 2}, "version: 2; this host reads version 1 (the file is newer: update the host)"),
    ({"kind": "targets"}, "kind: 'targets'; this host stores only 'digits' trajectories"),
    ({"rest_s": KeyError}, "rest_s: missing"),
    ({"extra": 1}, "extra: not a field of version 1"),
    ({"name": ""}, "name: must be a non-empty string"),
    ({"channels": 2}, "channels: 2, but digits has 3 per point"),
    ({"dwell_ms": 0}, "dwell_ms: must be an integer 1-3600000 (board ms), got 0"),
    ({"dwell_ms": 5000.5}, "dwell_ms: must be an integer 1-3600000 (board ms), got 5000.5"),
    ({"rest_s": -1}, "rest_s: must be a number 0-3600 (board seconds), got -1"),
    ({"rest_s": True}, "rest_s: must be a number 0-3600 (board seconds), got True"),
    ({"targets": [[0, 0]] * 12}, "targets: must be n x 3 (x, y, z mm), got shape (12, 2)"),
    ({"targets": [[0, 0, 0]] * 11 + [[0, 0, "x"]]}, "targets[11][2]: 'x' is not a number"),
    ({"targets": [[0, 0, 0]] * 11}, "digits: 12 rows for 11 targets"),
    ({"digits": [[1, 2, 3]] * 11 + [[1, 2]]}, "digits[11]: 2 values, the rows before it have 3"),
    ({"digits": [[1, 2, 3]] * 11 + [[1, 2, 3.5]]}, "digits[11][2]: 3.5 is not an integer"),
    ({"digits": [[1, 2, 3]] * 11 + [[1, 83, 3]]},
     "digits[11][1]: 83 is outside 0-82 (board.max_digit of channel 1)"),
    ({"model_id": "ABC"}, "model_id: must be 32 lowercase hex digits, got 'ABC'"),
    ({"kept_pass": 4}, "kept_pass: must be an integer 1-3 (the passes), got 4"),
    ({"passes": 5}, "passes: 5, but pass_errors_mm has 3 rows"),
    ({"pass_errors_mm": [[1.0, 0.5]] * 3}, "pass_errors_mm[0]: (1.0, 0.5) is not a mean and a max"),
    ({"error_mean_mm": 1.5}, "error_mean_mm: 1.5, but pass_errors_mm of the kept pass 2 says 1.4"),
    ({"board.max_digit": [82, 82]}, "board.max_digit: must be 3 integers 0-255 (one per channel)"),
    ({"board.board_id": ""}, "board.board_id: must be a non-empty string"),
    ({"board.serial": "x"}, "board.serial: not a field of version 1"),
])
def test_every_wrong_field_is_one_line_naming_the_file_and_the_field(tmp_path, changes, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(document(**changes)))
    with pytest.raises(LearnedTrajectoryError) as error:
        LearnedTrajectory.load(path)
    text = str(error.value)
    assert "\n" not in text and text.startswith(f"{path}: ") and message in text


def test_a_file_that_is_not_one_is_named(tmp_path):
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": ')
    with pytest.raises(LearnedTrajectoryError, match=r"broken.json: not JSON \(line 1"):
        LearnedTrajectory.load(broken)
    with pytest.raises(LearnedTrajectoryError, match="missing.json: cannot read"):
        LearnedTrajectory.load(tmp_path / "missing.json")
    listed = tmp_path / "list.json"
    listed.write_text("[]")
    with pytest.raises(LearnedTrajectoryError, match="not a learned-trajectory file"):
        LearnedTrajectory.load(listed)
    assert not is_learned_trajectory_file(listed) and not is_learned_trajectory_file(broken)


def test_building_one_checks_the_values_too():
    with pytest.raises(LearnedTrajectoryError, match="digits: must be n x N integers"):
        learned(digits=np.full((12, 3), 1.5))
    with pytest.raises(LearnedTrajectoryError, match=r"targets\[3\]: not finite"):
        targets = np.zeros((12, 3))
        targets[3, 1] = np.nan
        learned(targets=targets)
    with pytest.raises(LearnedTrajectoryError, match="channels: 9 digits per point"):
        learned(digits=np.zeros((12, 9)))
    assert learned(kept_pass=np.int64(3)).kept_pass == 3  # numpy scalars are plain values
