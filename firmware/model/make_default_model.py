#!/usr/bin/env python3
"""Fit the small default model committed in firmware/model/ and generate its tables.

The default model is fitted to the simulated pneumatic module (host.sim.module.PneumaticModule:
three chambers, inputs 0..82 digits, a tip hanging down from the base over about 25 x 25 x 13
cm), so a fresh build can drive the virtual Due before any real model is trained. Fitting
follows the thesis: k-means (14 clusters) on the tip positions, a decision tree from position to
cluster (small leaves: about 900 nodes, the thesis' scale), per cluster a first-order fit
s = omega + W alpha and its pseudoinverse A = W^+ (eq. 2.35-2.37), input bounds = the cluster's
sampled input range.

    python3 firmware/model/make_default_model.py          # rewrites default_model_tables.*
"""
from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

import numpy as np
from sklearn.cluster import KMeans
from sklearn.tree import DecisionTreeClassifier

from host.sim.module import PneumaticModule

sys.path.insert(0, str(Path(__file__).resolve().parent))
import generate_tables  # noqa: E402  (sibling script, not a package)

MAX_DIGIT = 82


def module_tip(digits: np.ndarray) -> np.ndarray:
    """Tip position (mm) of the simulated module for inputs (n, 3) in digits 0..82."""
    return PneumaticModule(max_digit=MAX_DIGIT).tip(np.asarray(digits, dtype=np.float64))


def fit_model(seed: int = 0, samples: int = 10000, clusters: int = 14,
              min_samples_leaf: int = 2) -> dict:
    """Sampled module -> the dict generate_tables' command line reads (+ training_tips)."""
    rng = np.random.default_rng(seed)
    digits = rng.integers(0, MAX_DIGIT + 1, size=(samples, 3)).astype(np.float64)
    tips = module_tip(digits)
    labels = KMeans(n_clusters=clusters, n_init=4, random_state=seed).fit_predict(tips)
    tree = DecisionTreeClassifier(min_samples_leaf=min_samples_leaf, random_state=seed)
    tree.fit(tips, labels)
    gain = np.empty((clusters, 3, 3))
    offset = np.empty((clusters, 3))
    lower = np.empty((clusters, 3))
    upper = np.empty((clusters, 3))
    for k in range(clusters):
        members = labels == k
        design = np.column_stack([np.ones(members.sum()), digits[members]])
        coef, *_ = np.linalg.lstsq(design, tips[members], rcond=None)  # s = omega + W alpha
        offset[k] = coef[0]
        gain[k] = np.linalg.pinv(coef[1:].T)  # A = W^+, digits per mm
        lower[k] = digits[members].min(axis=0)
        upper[k] = digits[members].max(axis=0)
    model = {"tree": tree, "gain": gain, "offset": offset, "lower": lower, "upper": upper}
    model["model_id"] = model_id(model)
    model["training_tips"] = tips  # mm, what the tree was fitted on (tests use it)
    return model


def model_id(model: dict) -> bytes:
    """16-byte content hash over the tree and the per-cluster tables."""
    digest = hashlib.blake2b(digest_size=16)
    t = model["tree"].tree_
    for array in (t.children_left, t.children_right, t.feature, t.threshold,
                  np.argmax(t.value[:, 0, :], axis=1), model["gain"], model["offset"],
                  model["lower"], model["upper"]):
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.digest()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0, help="seed of samples and k-means")
    parser.add_argument("--out-dir", type=Path, default=Path(__file__).resolve().parent,
                        help="where default_model_tables.h/.cpp go (default: this folder)")
    args = parser.parse_args(argv)
    model = fit_model(seed=args.seed)
    provenance = (f"default model: firmware/model/make_default_model.py --seed {args.seed} "
                  f"(host.sim PneumaticModule, 14 clusters)")
    paths = generate_tables.write_tables(
        args.out_dir, "default_model_tables", model["tree"], model["gain"], model["offset"],
        model["lower"], model["upper"], model["model_id"], provenance=provenance)
    print(f"model id {model['model_id'].hex()}, {model['tree'].tree_.node_count} tree nodes; "
          f"wrote {paths[0]} and {paths[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
