"""The board's tree walk (firmware model.cpp over tables from generate_tables.py) agrees with
scikit-learn's DecisionTreeClassifier.predict exactly, also on both sides of every split."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "firmware" / "model"))
import generate_tables  # noqa: E402
import make_default_model  # noqa: E402

EVALUATOR_MAIN = r"""
#include <cstdio>
#include "fixture_tables.h"
// Reads float32 (x, y, z) triples from stdin, writes one class byte per triple.
int main() {
  const rig::Model model(&rig::fixture_tables);
  if (!model.loaded()) return 3;
  float target[3];
  while (std::fread(target, sizeof(float), 3, stdin) == 3) {
    std::fputc(model.predict_cluster(target), stdout);
  }
  return 0;
}
"""


@pytest.fixture(scope="module")
def fitted():
    model = make_default_model.fit_model(seed=1, samples=10000, clusters=14, min_samples_leaf=2)
    return model


@pytest.fixture(scope="module")
def evaluator(fitted, tmp_path_factory):
    compiler = shutil.which("g++")
    if compiler is None:
        pytest.skip("g++ not installed")
    out = tmp_path_factory.mktemp("tree_exact")
    generate_tables.write_tables(out, "fixture_tables", fitted["tree"], fitted["gain"],
                                 fitted["offset"], fitted["lower"], fitted["upper"],
                                 fitted["model_id"])
    (out / "main.cpp").write_text(EVALUATOR_MAIN)
    binary = out / "evaluate"
    subprocess.run(
        [compiler, "-std=c++17", "-O2", "-I", str(ROOT / "firmware/lib/rig_core/include"),
         "-I", "/usr/include/eigen3", "-I", str(out), "-DEIGEN_NO_DEBUG",
         str(out / "main.cpp"), str(out / "fixture_tables.cpp"),
         str(ROOT / "firmware/lib/rig_core/src/model.cpp"), "-o", str(binary)],
        check=True, capture_output=True, timeout=300)

    def run(points: np.ndarray) -> np.ndarray:
        data = np.ascontiguousarray(points, dtype=np.float32).tobytes()
        done = subprocess.run([str(binary)], input=data, capture_output=True, check=True,
                              timeout=60)
        return np.frombuffer(done.stdout, dtype=np.uint8).astype(np.int64)

    return run


def split_points(tree, reach_from: np.ndarray):
    """For every split: a float32 point reaching it with the tested feature set to the largest
    float32 <= threshold, and the same point with the next float32 above."""
    t = tree.tree_
    paths = tree.decision_path(reach_from).tocsc()
    below, above, nodes = [], [], []
    for node in np.flatnonzero(t.children_left != -1):
        reaching = paths[:, node].nonzero()[0]
        assert reaching.size, f"no sample reaches node {node}"
        point = reach_from[reaching[0]]
        low = generate_tables.float32_floor(float(t.threshold[node]))
        high = np.nextafter(low, np.float32(np.inf))
        for value, bucket in ((low, below), (high, above)):
            p = point.copy()
            p[t.feature[node]] = value
            bucket.append(p)
        nodes.append(node)
    return np.array(below), np.array(above), np.array(nodes)


def test_tree_is_thesis_scale(fitted):
    tree = fitted["tree"]
    assert len(tree.classes_) == 14
    assert 800 <= tree.tree_.node_count <= 1000


def test_random_points_agree_exactly(fitted, evaluator):
    rng = np.random.default_rng(11)
    points = rng.uniform([-150, -150, -250], [150, 150, -80], size=(20000, 3)).astype(np.float32)
    expected = fitted["tree"].predict(points)
    got = evaluator(points)
    assert got.shape == expected.shape
    disagree = np.flatnonzero(got != expected)
    assert disagree.size == 0, f"{disagree.size} of {len(points)} disagree, e.g. {points[disagree[:3]]}"


def test_every_split_boundary_agrees_exactly(fitted, evaluator):
    tree = fitted["tree"]
    # Every node is reached by some training sample (as float32, the way predict sees it).
    below, above, nodes = split_points(tree, fitted["training_tips"].astype(np.float32))
    # The cases straddle the split: sklearn sends `below` left and `above` right at that node.
    t = tree.tree_
    went_left = tree.decision_path(below)[np.arange(len(nodes)), t.children_left[nodes]]
    went_right = tree.decision_path(above)[np.arange(len(nodes)), t.children_right[nodes]]
    assert np.all(np.asarray(went_left) == 1) and np.all(np.asarray(went_right) == 1)
    points = np.vstack([below, above])
    expected = tree.predict(points)
    got = evaluator(points)
    disagree = np.flatnonzero(got != expected)
    assert disagree.size == 0, f"{disagree.size} of {len(points)} boundary points disagree"


def test_signed_zero_and_exact_thresholds_agree(fitted, evaluator):
    tree = fitted["tree"]
    t = tree.tree_
    internal = np.flatnonzero(t.children_left != -1)
    rng = np.random.default_rng(13)
    base = rng.uniform([-150, -150, -250], [150, 150, -80], size=(len(internal), 3))
    base = base.astype(np.float32)
    # float32(threshold) itself (may be just above the float64 threshold), and signed zeros.
    base[np.arange(len(internal)), t.feature[internal]] = t.threshold[internal].astype(np.float32)
    zeros = np.array([[0.0, 0.0, -200.0], [-0.0, -0.0, -200.0], [-0.0, 0.0, -0.0],
                      [0.0, -0.0, 0.0]], dtype=np.float32)
    points = np.vstack([base, zeros])
    assert np.array_equal(evaluator(points), tree.predict(points))
