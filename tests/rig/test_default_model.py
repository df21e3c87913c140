"""The committed compiled-in model (firmware/model/compiled_in_model.cpp) is what the command
lines in firmware/model/README.md make: they run here, and the result matches the committed
image within the README's tolerances (not bytes: a library update that changes nothing material
must not break this)."""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from host.board_model import read_image
from host.cli import main

ROOT = Path(__file__).resolve().parents[2]
MODEL_DIR = ROOT / "firmware" / "model"


def image_of_source(path: Path):
    body = path.read_text().split("= {", 1)[1].split("};", 1)[0]
    return read_image(bytes(int(b, 16) for b in re.findall(r"0x([0-9A-F]{2})", body)))


def readme_commands():
    text = (MODEL_DIR / "README.md").read_text()
    block = text.split("## How the committed one is made", 1)[1].split("```", 2)[1]
    return [shlex.split(line)[1:] for line in block.splitlines() if line.startswith("host ")]


def test_the_readme_commands_rebuild_the_committed_model(tmp_path, monkeypatch, capsys):
    committed = image_of_source(MODEL_DIR / "compiled_in_model.cpp")
    monkeypatch.chdir(tmp_path)
    commands = readme_commands()
    assert [c[0] for c in commands] == ["simulate", "train", "export-model"]
    for argv in commands:
        if argv[0] == "export-model":
            argv = argv + ["--out", str(tmp_path)]
        assert main(argv) == 0, (argv, capsys.readouterr())
    fresh = image_of_source(tmp_path / "compiled_in_model.cpp")
    assert committed.model_id.hex() in (MODEL_DIR / "README.md").read_text()
    for field in ("channels", "refine_order", "clusters", "candidates", "refine_iterations",
                  "flags", "internal_count"):
        assert getattr(fresh, field) == getattr(committed, field), field
    # the tree: the same structure and leaves, thresholds within 1e-3 mm
    assert np.array_equal(fresh.nodes["left_feature"], committed.nodes["left_feature"])
    assert np.array_equal(fresh.nodes["right"], committed.nodes["right"])
    assert np.array_equal(fresh.leaves, committed.leaves)
    def key_to_float(keys):
        keys = keys.astype(np.int64)
        bits = np.where(keys < 0, (-keys) | 0x80000000, keys).astype(np.uint32)
        return bits.view(np.float32).astype(float)
    np.testing.assert_allclose(key_to_float(fresh.nodes["key"]), key_to_float(committed.nodes["key"]),
                               rtol=0, atol=1e-3)
    for table in ("gain", "offset", "lower", "upper", "scaling", "weights_mm"):
        np.testing.assert_allclose(getattr(fresh, table), getattr(committed, table),
                                   rtol=1e-4, atol=1e-4, err_msg=table)
    # the anchors: the same grid, tips within 0.02 mm, local inverses within 0.1 % (+ 2 units)
    assert (fresh.tip_exponent, fresh.gain_exponent) == (committed.tip_exponent, committed.gain_exponent)
    assert np.array_equal(fresh.anchor_starts, committed.anchor_starts)
    assert np.array_equal(fresh.anchor_digits, committed.anchor_digits)
    np.testing.assert_allclose(np.ldexp(fresh.anchor_tips.astype(float), -fresh.tip_exponent),
                               np.ldexp(committed.anchor_tips.astype(float), -committed.tip_exponent),
                               rtol=0, atol=0.02, err_msg="anchor tips")
    np.testing.assert_allclose(fresh.anchor_gains, committed.anchor_gains, rtol=1e-3, atol=2,
                               err_msg="anchor local inverses")
    np.testing.assert_array_equal(fresh.anchor_steps, committed.anchor_steps)


@pytest.mark.parametrize("target", ["due", "native"])
def test_export_refuses_a_model_the_board_cannot_run(tmp_path, capsys, target):
    from host.learn import LocalPolynomialKinematics
    from host.model_file import save_model
    rng = np.random.default_rng(0)
    inputs = rng.uniform(0, 82, size=(400, 3))
    two_points = np.column_stack([inputs, inputs * 2]) - 150.0  # 6 coordinates: 2 tracked points
    path = tmp_path / "two.json"
    save_model(LocalPolynomialKinematics(order=1).fit(inputs, two_points), path)
    assert main(["export-model", str(path), "--target", target, "--out", str(tmp_path)]) == 2
    assert "tracks 2 points; the board's tree takes the x, y, z of one tracked point" in capsys.readouterr().err
    lengths = rng.uniform(100, 300, size=(400, 3))  # the BHA's lengths in mm: not valve digits
    path = tmp_path / "bha.json"
    save_model(LocalPolynomialKinematics(order=1).fit(lengths, lengths - 200.0), path)
    assert main(["export-model", str(path), "--target", target, "--out", str(tmp_path)]) == 2
    assert "the board's inputs are valve digits 0..255" in capsys.readouterr().err
    assert not (tmp_path / "compiled_in_model.cpp").exists()
