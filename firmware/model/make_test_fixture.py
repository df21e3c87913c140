#!/usr/bin/env python3
"""Generate the model test fixture of tests/firmware/test_model.cpp.

A small model (5 clusters, 4 channels so the runtime channel count is exercised) fitted to the
simulated module, compiled by generate_tables.py, plus reference cases computed here with
scikit-learn's predict and numpy: random targets inside and around the workspace, and for every
split the largest float32 at or below its threshold and the next float32 above, at a point that
reaches the split. Affine references are computed in float64 from the float32 tables; cases whose
unrounded result lies within 1e-3 of a rounding boundary are left out (float32 on the board may
round them either way).

    python3 firmware/model/make_test_fixture.py     # rewrites tests/firmware/test_model_fixture*
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from sklearn.cluster import KMeans
from sklearn.tree import DecisionTreeClassifier

sys.path.insert(0, str(Path(__file__).resolve().parent))
import generate_tables  # noqa: E402
import make_default_model  # noqa: E402

CLUSTERS = 5
CHANNELS = 4
ROOT = Path(__file__).resolve().parents[2]


def fit_fixture(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    digits = rng.integers(0, make_default_model.MAX_DIGIT + 1, size=(800, 3))
    tips = make_default_model.module_tip(digits)
    labels = KMeans(n_clusters=CLUSTERS, n_init=2, random_state=seed).fit_predict(tips)
    tree = DecisionTreeClassifier(max_depth=6, random_state=seed).fit(tips, labels)
    lower = rng.integers(0, 40, size=(CLUSTERS, CHANNELS)).astype(float)
    upper = lower + rng.integers(100, 215, size=(CLUSTERS, CHANNELS))
    gain = rng.normal(0.0, 0.25, size=(CLUSTERS, CHANNELS, 3))
    # omega is the tip at zero input: place it so the cluster centre maps near mid-range inputs
    centres = np.array([tips[labels == k].mean(axis=0) for k in range(CLUSTERS)])
    middle = (lower + upper) / 2
    offset = np.array([c - np.linalg.pinv(a) @ m for c, a, m in zip(centres, gain, middle)])
    model = {"tree": tree, "gain": gain, "offset": offset, "lower": lower, "upper": upper}
    model["model_id"] = bytes(rng.integers(0, 256, size=16, dtype=np.uint8))
    return model


def split_cases(tree, rng) -> np.ndarray:
    """Float32 targets on both sides of every split, at a point that reaches the split."""
    t = tree.tree_
    lo = np.array([-140.0, -130.0, -240.0])
    hi = np.array([130.0, 130.0, -90.0])
    cases = []

    def visit(node, lower, upper):
        if t.children_left[node] == -1:
            return
        f, thr = t.feature[node], t.threshold[node]
        point = rng.uniform(lower, upper).astype(np.float32)
        below = generate_tables.float32_floor(thr)
        above = np.nextafter(below, np.float32(np.inf))
        for value in (below, above):
            p = point.copy()
            p[f] = value
            cases.append(p)
        left_upper, right_lower = upper.copy(), lower.copy()
        left_upper[f] = min(upper[f], thr)
        right_lower[f] = max(lower[f], thr)
        visit(t.children_left[node], lower, left_upper)
        visit(t.children_right[node], right_lower, upper)

    visit(0, lo, hi)
    return np.array(cases, dtype=np.float32)


def reference(model: dict, targets: np.ndarray):
    clusters = model["tree"].predict(targets)
    gain = np.asarray(model["gain"], np.float32).astype(np.float64)
    offset = np.asarray(model["offset"], np.float32).astype(np.float64)
    lower = np.asarray(model["lower"], np.float32).astype(np.float64)
    upper = np.asarray(model["upper"], np.float32).astype(np.float64)
    raw = np.einsum("nij,nj->ni", gain[clusters], targets.astype(np.float64) - offset[clusters])
    alpha = np.clip(raw, lower[clusters], upper[clusters])
    clamped = np.any((raw < lower[clusters]) | (raw > upper[clusters]), axis=1)
    digits = np.floor(alpha + 0.5).astype(int)  # alpha >= 0: half away from zero
    fraction = alpha - np.floor(alpha)
    unambiguous = np.all(np.abs(fraction - 0.5) > 1e-3, axis=1)
    return clusters, alpha, digits, clamped, unambiguous


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out-dir", type=Path, default=ROOT / "tests" / "firmware")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    model = fit_fixture(args.seed)
    generate_tables.write_tables(
        args.out_dir, "test_model_fixture_tables", model["tree"], model["gain"], model["offset"],
        model["lower"], model["upper"], model["model_id"],
        provenance=f"test fixture: firmware/model/make_test_fixture.py --seed {args.seed}")
    inside = rng.uniform([-130, -120, -230], [120, 120, -100], size=(150, 3))
    around = rng.uniform([-400, -400, -500], [400, 400, 100], size=(50, 3))
    random_targets = np.vstack([inside, around]).astype(np.float32)
    boundary = split_cases(model["tree"], rng)
    lines = []
    for kind, targets in (("random", random_targets), ("split", boundary)):
        clusters, alpha, digits, clamped, keep = reference(model, targets)
        for i in np.flatnonzero(keep):
            target = ", ".join(f"{float(v)!r}f" for v in targets[i])
            lines.append(
                f"    {{{{{target}}}, {clusters[i]}, {{{', '.join(map(str, digits[i]))}}}, "
                f"{{{', '.join(f'{float(a)!r}f' for a in alpha[i])}}}, "
                f"{'true' if clamped[i] else 'false'}}},  // {kind}")
    header = (
        "// GENERATED by firmware/model/make_test_fixture.py - do not edit by hand.\n"
        "// Reference results of scikit-learn predict + numpy for test_model_fixture_tables.\n"
        "#pragma once\n\n#include <cstdint>\n\n"
        f"constexpr int kFixtureChannels = {CHANNELS};\n"
        f"constexpr int kFixtureClusters = {CLUSTERS};\n"
        f"constexpr int kFixtureTreeNodes = {model['tree'].tree_.node_count};\n"
        f"constexpr uint8_t kFixtureModelId[16] = {{"
        f"{', '.join(str(b) for b in model['model_id'])}}};\n\n"
        "struct ModelReferenceCase {\n  float target[3];\n  uint8_t cluster;\n"
        f"  uint8_t digits[{CHANNELS}];\n  float alpha[{CHANNELS}];  // clamped, unrounded\n"
        "  bool clamped;\n};\n\n"
        f"constexpr ModelReferenceCase kModelReferenceCases[{len(lines)}] = {{\n"
        + "\n".join(lines) + "\n};\n")
    path = args.out_dir / "test_model_fixture_reference.h"
    path.write_text(header)
    print(f"wrote {len(lines)} reference cases ({len(boundary)} split targets before filtering) "
          f"to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
