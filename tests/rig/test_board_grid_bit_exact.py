"""The board's answers are shown, not assumed, on every model of the board-versus-host grid
(tests/rig/board_grid.py: 2 plants x 4/14/64 clusters x 6 (order, ik order) pairs):

- the host's float32 reference and the native core (tools/model_eval) agree bit for bit on
  10,000 targets per model;
- the native core and the same evaluation compiled for the Cortex-M3 with the project's
  toolchain (build/firmware/cortex-m3/model_eval_m3.elf, `make firmware-size`), run under QEMU's
  mps2-an385 Cortex-M3 with semihosting, agree bit for bit on 1,000 targets per model:
  digits, cluster, clamped and predicted error.

Beyond the grid's three channels, models of 1, 2, 4, 5 and 8 channels on a smooth synthetic
plant take the other paths of Eigen's LDLT (its pivots, its matrix-vector kernel from four
channels on) and of the digits (rounding above four channels): the same two comparisons.
"""
from __future__ import annotations

import shutil
import subprocess
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from board_grid import CELLS, MAX_DIGIT, cell_id, model, plant_data
from build_required import missing
from host.board_model import BoardReference, build_image
from host.learn import LocalPolynomialKinematics

ROOT = Path(__file__).resolve().parents[2]
NATIVE = ROOT / "build" / "firmware" / "tools" / "model_eval"
M3 = ROOT / "build" / "firmware" / "cortex-m3" / "model_eval_m3.elf"
LIMITS = (82, 60, 82)


def record(channels: int = 3) -> np.dtype:
    return np.dtype([("cluster", "u1"), ("digits", "u1", (channels,)), ("clamped", "u1"),
                     ("predicted", "<f4")])


def grid_targets(plant: str, count: int) -> np.ndarray:
    """Reachable tips, noisy ones around them and targets far outside the workspace."""
    rng = np.random.default_rng(14)
    tip = plant_data(plant)[2]
    reachable = tip(rng.integers(0, MAX_DIGIT + 1, size=(count, 3)).astype(float))
    far = rng.uniform(-300, 300, size=(count // 5, 3))
    noisy = reachable[: count // 5] + rng.normal(0, 5, size=(count // 5, 3))
    return np.vstack([reachable[: count - 2 * (count // 5)], noisy, far]).astype(np.float32)


def native(image, targets, tmp_path, limits=LIMITS) -> np.ndarray:
    if not NATIVE.is_file():
        missing(f"{NATIVE} not built (make firmware)")
    path = tmp_path / "image.bin"
    path.write_bytes(image.data)
    done = subprocess.run([str(NATIVE), str(path), *map(str, limits)], input=targets.tobytes(),
                          capture_output=True, timeout=300)
    assert done.returncode == 0 and not done.stderr, done.stderr.decode()[-2000:]
    return np.frombuffer(done.stdout, dtype=record(len(limits)))


def cortex_m3(image, targets, tmp_path, limits=LIMITS) -> np.ndarray:
    qemu = shutil.which("qemu-system-arm")
    if not M3.is_file() or qemu is None:
        missing(f"needs {M3} (make firmware-size) and qemu-system-arm (scripts/setup)")
    (tmp_path / "image.bin").write_bytes(image.data)
    (tmp_path / "targets.bin").write_bytes(targets.tobytes())
    args = ["model_eval", "--in", "targets.bin", "--out", "answers.bin", "image.bin", *map(str, limits)]
    done = subprocess.run([qemu, "-M", "mps2-an385", "-cpu", "cortex-m3", "-nographic", "-monitor",
                           "none", "-serial", "none", "-semihosting-config",
                           "enable=on,target=native," + ",".join(f"arg={a}" for a in args),
                           "-kernel", str(M3)], cwd=tmp_path, capture_output=True, timeout=300)
    assert done.returncode == 0, (done.returncode, done.stdout[-2000:], done.stderr[-2000:])
    return np.frombuffer((tmp_path / "answers.bin").read_bytes(), dtype=record(len(limits)))


def assert_same(a, b):
    assert len(a) == len(b)
    for field in ("digits", "cluster", "clamped"):
        assert np.array_equal(a[field], b[field]), f"{field} differ on {np.sum(np.any((a[field] != b[field]).reshape(len(a), -1), axis=1))} targets"
    assert np.array_equal(a["predicted"].view(np.uint32), b["predicted"].view(np.uint32)), \
        "predicted errors differ"


@pytest.mark.parametrize("cell", CELLS, ids=[cell_id(c) for c in CELLS])
def test_host_reference_and_native_core_agree_bit_for_bit(cell, tmp_path):
    image = build_image(model(cell), bytes(16))
    targets = grid_targets(cell[0], 10_000)
    reference = BoardReference(image).inverse(targets, LIMITS)
    expected = np.empty(len(targets), dtype=record())
    expected["cluster"], expected["digits"] = reference.cluster, reference.digits
    expected["clamped"], expected["predicted"] = reference.clamped, reference.predicted_error_mm
    assert_same(native(image, targets, tmp_path), expected)


@pytest.mark.parametrize("cell", CELLS, ids=[cell_id(c) for c in CELLS])
def test_native_core_and_cortex_m3_agree_bit_for_bit(cell, tmp_path):
    image = build_image(model(cell), bytes(16))
    targets = grid_targets(cell[0], 1_000)
    assert_same(cortex_m3(image, targets, tmp_path), native(image, targets, tmp_path))


# ------------------------------------------------------------------- other channel counts
CHANNEL_MODELS = [(1, 3, 2), (2, 3, 3), (4, 3, 3), (5, 3, 3), (8, 2, 3), (8, 3, 1)]  # N, order, K


def synthetic_tip(digits: np.ndarray) -> np.ndarray:
    """A smooth tip (mm) of any number of valve digits 0..82."""
    n, s = digits.shape[1], digits / 82.0
    w = np.linspace(0.5, 1.5, n)
    x = 60 * np.sum(np.sin(1.3 * s * w) * np.cos(0.4 * np.arange(n)), axis=1)
    y = 60 * np.sum(np.sin(1.1 * s * w[::-1]) * np.sin(0.4 * np.arange(n) + 0.3), axis=1)
    z = -100 + 30 * np.sum(s ** 2 * w, axis=1) - 10 * s[:, 0] * s[:, -1]
    return np.column_stack([x, y, z])


@lru_cache(maxsize=None)
def channel_case(channels: int, order: int, clusters: int):
    """(image, targets, limits): reachable tips, then far ones."""
    rng = np.random.default_rng(channels)
    digits = rng.integers(0, MAX_DIGIT + 1, size=(4000, channels)).astype(float)
    estimator = LocalPolynomialKinematics(n_clusters=clusters, order=order, n_candidates=2,
                                          quantize=True, random_state=0).fit(
        digits, synthetic_tip(digits) + rng.normal(0, 0.3, size=(len(digits), 3)))
    reachable = synthetic_tip(rng.integers(0, MAX_DIGIT + 1, size=(2500, channels)).astype(float))
    targets = np.vstack([reachable, rng.uniform(-300, 300, size=(500, 3))]).astype(np.float32)
    limits = tuple(int(v) for v in rng.integers(40, MAX_DIGIT + 1, size=channels))
    return build_image(estimator, bytes(16)), targets, limits


@pytest.mark.parametrize("channels, order, clusters", CHANNEL_MODELS,
                         ids=[f"{n}ch-order{d}-K{k}" for n, d, k in CHANNEL_MODELS])
def test_every_channel_count_agrees_bit_for_bit_host_native_and_cortex_m3(channels, order,
                                                                          clusters, tmp_path):
    image, targets, limits = channel_case(channels, order, clusters)
    reference = BoardReference(image).inverse(targets, limits)
    expected = np.empty(len(targets), dtype=record(channels))
    expected["cluster"], expected["digits"] = reference.cluster, reference.digits
    expected["clamped"], expected["predicted"] = reference.clamped, reference.predicted_error_mm
    on_native = native(image, targets, tmp_path, limits)
    assert_same(on_native, expected)
    assert_same(cortex_m3(image, targets[:1000], tmp_path, limits), on_native[:1000])
