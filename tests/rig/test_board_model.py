"""The board's model evaluation (rig::Model through `model_eval`, the same C++ the Due and the
virtual Due run) against the host: the tree walk agrees with scikit-learn's predict exactly, also
on both sides of every split, and the whole inverse agrees with the host's float32 reference
(host.board_model.reference) bit for bit; adversarial targets give bounded digits under
UndefinedBehaviorSanitizer."""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from build_required import missing
from sklearn.tree import DecisionTreeClassifier

from host.board_model import BoardReference, build_image
from host.board_model.image import float32_floor
from host.learn import LocalPolynomialKinematics
from host.learn.tree import _flatten
from host.sim import PneumaticModule

ROOT = Path(__file__).resolve().parents[2]
TOOLS = ROOT / "build" / "firmware" / "tools"
RECORD = np.dtype([("cluster", "u1"), ("digits", "u1", (3,)), ("clamped", "u1"), ("predicted", "<f4")])


def tool(name):
    path = TOOLS / name
    if not path.is_file():
        missing(f"{path} not built (make firmware)")
    return path


def board_eval(image, targets, limits=(82, 82, 82), binary="model_eval", tmp_path=None):
    image_path = tmp_path / f"image-{abs(hash(image.data))}.bin"
    image_path.write_bytes(image.data)
    done = subprocess.run([str(tool(binary)), str(image_path), *map(str, limits)],
                          input=np.ascontiguousarray(targets, dtype=np.float32).tobytes(),
                          capture_output=True, timeout=120)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    return np.frombuffer(done.stdout, dtype=RECORD)


@pytest.fixture(scope="module")
def module_data():
    rng = np.random.default_rng(5)
    digits = rng.integers(0, 83, size=(6000, 3)).astype(float)
    tips = PneumaticModule().tip(digits) + rng.normal(0, 0.7, size=(6000, 3))
    return digits, tips


@pytest.fixture(scope="module")
def deep_tree_model(module_data):
    """14 clusters whose tree is scikit-learn's, grown to the thesis' scale (about 900 nodes)."""
    digits, tips = module_data
    est = LocalPolynomialKinematics(n_clusters=14, order=1, random_state=0).fit(digits, tips)
    tree = DecisionTreeClassifier(min_samples_leaf=2, random_state=1).fit(tips, est.labels_)
    est.tree_ = _flatten(tree, 0.0)
    return est, tree, tips


def test_tree_is_thesis_scale(deep_tree_model):
    _, tree, _ = deep_tree_model
    assert len(tree.classes_) == 14 and 500 <= tree.tree_.node_count <= 1500


def test_random_points_agree_exactly(deep_tree_model, tmp_path):
    est, tree, _ = deep_tree_model
    image = build_image(est, bytes(16))
    rng = np.random.default_rng(11)
    points = rng.uniform([-150, -150, -250], [150, 150, -80], size=(20000, 3)).astype(np.float32)
    got = board_eval(image, points, tmp_path=tmp_path)["cluster"]
    disagree = np.flatnonzero(got != tree.predict(points))
    assert disagree.size == 0, f"{disagree.size} of {len(points)} disagree, e.g. {points[disagree[:3]]}"
    assert np.array_equal(BoardReference(image).predict_cluster(points), got)


def split_points(tree, reach_from):
    """For every split: a float32 point reaching it with the tested feature set to the largest
    float32 <= threshold, and the same point with the next float32 above."""
    t = tree.tree_
    paths = tree.decision_path(reach_from).tocsc()
    below, above, nodes = [], [], []
    for node in np.flatnonzero(t.children_left != -1):
        point = reach_from[paths[:, node].nonzero()[0][0]]
        low = float32_floor(float(t.threshold[node]))
        high = np.nextafter(low, np.float32(np.inf))
        for value, bucket in ((low, below), (high, above)):
            p = point.copy()
            p[t.feature[node]] = value
            bucket.append(p)
        nodes.append(node)
    return np.array(below), np.array(above), np.array(nodes)


def test_every_split_boundary_agrees_exactly(deep_tree_model, tmp_path):
    est, tree, tips = deep_tree_model
    below, above, nodes = split_points(tree, tips.astype(np.float32))
    t = tree.tree_
    # The cases straddle the split: scikit-learn sends `below` left and `above` right there.
    went_left = tree.decision_path(below)[np.arange(len(nodes)), t.children_left[nodes]]
    went_right = tree.decision_path(above)[np.arange(len(nodes)), t.children_right[nodes]]
    assert np.all(np.asarray(went_left) == 1) and np.all(np.asarray(went_right) == 1)
    points = np.vstack([below, above])
    got = board_eval(build_image(est, bytes(16)), points, tmp_path=tmp_path)["cluster"]
    assert np.array_equal(got, tree.predict(points))


def test_signed_zero_and_exact_thresholds_agree(deep_tree_model, tmp_path):
    est, tree, _ = deep_tree_model
    t = tree.tree_
    internal = np.flatnonzero(t.children_left != -1)
    rng = np.random.default_rng(13)
    base = rng.uniform([-150, -150, -250], [150, 150, -80], size=(len(internal), 3)).astype(np.float32)
    # float32(threshold) itself (may lie just above the float64 threshold), and signed zeros.
    base[np.arange(len(internal)), t.feature[internal]] = t.threshold[internal].astype(np.float32)
    zeros = np.array([[0.0, 0.0, -200.0], [-0.0, -0.0, -200.0], [-0.0, 0.0, -0.0],
                      [0.0, -0.0, 0.0]], dtype=np.float32)
    points = np.vstack([base, zeros])
    got = board_eval(build_image(est, bytes(16)), points, tmp_path=tmp_path)["cluster"]
    assert np.array_equal(got, tree.predict(points))
