"""The board is as good as the host on every model the grid of issue 14 exports
(tests/rig/board_grid.py: the default module and the module with hysteresis and creep, 4, 14 and
64 clusters, (order, ik order) in (1,1) (2,1) (2,2) (3,1) (3,2) (3,3), `--candidates 2 --refine
--quantize`, 2 refinement iterations; the noise-free static tips of 2000 random whole-digit
vectors, graded by the plant's noise-free static tip at the answered digits):

- the board's mean tip error is within 2 % of the host's;
- its worst is at most 1.2 x the host's worst.

The board is its float32 reference, which equals the native core and the Cortex-M3 bit for bit
(tests/rig/test_board_grid_bit_exact.py). And the case that motivated the anchors: targets of the
compiled-in model whose best cluster is not among their tree leaf's candidates.
"""
from __future__ import annotations

import shlex
from pathlib import Path

import numpy as np
import pytest

from board_grid import CELLS, cell_id, evaluate
from host.board_model import BoardReference, build_image
from host.cli import main
from host.learn import LocalPolynomialKinematics
from host.model_file import read_model_document
from host.sim import PneumaticModule

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("cell", CELLS, ids=[cell_id(c) for c in CELLS])
def test_the_board_is_within_the_goal_of_the_host(cell):
    r = evaluate(cell)
    assert r.board_mean <= 1.02 * r.host_mean, (
        f"board mean {r.board_mean:.4f} mm > 1.02 x host mean {r.host_mean:.4f} mm")
    assert r.board_max <= 1.2 * r.host_max, (
        f"board max {r.board_max:.3f} mm > 1.2 x host max {r.host_max:.3f} mm")


@pytest.fixture(scope="module")
def compiled_in_estimator(tmp_path_factory, monkeypatch_module):
    """The compiled-in model's host estimator, made by firmware/model/README.md's lines."""
    work = tmp_path_factory.mktemp("compiled_in")
    monkeypatch_module.chdir(work)
    text = (ROOT / "firmware" / "model" / "README.md").read_text()
    block = text.split("## How the committed one is made", 1)[1].split("```", 2)[1]
    for line in block.splitlines():
        argv = shlex.split(line)[1:]
        if argv and argv[0] in ("simulate", "train"):
            assert main(argv) == 0, argv
    return LocalPolynomialKinematics.from_dict(read_model_document(work / "model.json")["model"])


@pytest.fixture(scope="module")
def monkeypatch_module():
    patch = pytest.MonkeyPatch()
    yield patch
    patch.undo()


def test_targets_whose_best_cluster_the_leaf_does_not_list_are_no_worse_on_the_board(
        compiled_in_estimator):
    # random reachable targets of the default module (3 x 2000) whose minimum-error cluster is
    # not among their leaf's 2 candidates: the host's refinement crosses into that cluster's
    # region inside a candidate's box and is judged there; so does the board, from its anchors
    est, robot = compiled_in_estimator, PneumaticModule()
    tips = robot.tip(np.vstack([np.random.default_rng(seed).integers(0, 83, size=(2000, 3))
                                for seed in range(3)]).astype(float))
    _, best_cluster = est.inverse(tips, select="min", return_cluster=True)
    unlisted = ~np.any(est._leaf_candidates(tips, 2) == best_cluster[:, None], axis=1)
    assert unlisted.sum() >= 50
    tips = tips[unlisted]
    host = np.clip(est.inverse(tips), 0, 82)
    board = BoardReference(build_image(est, bytes(16))).inverse(tips, (82, 82, 82)).digits
    host_error = np.linalg.norm(robot.tip(host) - tips, axis=1)
    board_error = np.linalg.norm(robot.tip(board.astype(float)) - tips, axis=1)
    assert board_error.mean() <= 1.02 * host_error.mean(), (board_error.mean(), host_error.mean())
    assert board_error.max() <= host_error.max(), (board_error.max(), host_error.max())
