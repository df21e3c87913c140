"""Batched projected Levenberg-Marquardt inverse vs per-target SLSQP on the same 2400 targets.

Robot: the simulated silicone module (host.sim.module.PneumaticModule, 3 valve digits 0..82 ->
tip in mm), 8000 random integer digit triples (seeded), 70 % for training (5600) and the 30 %
held out (2400) as inverse targets, tracker noise sigma 0.5 mm per axis. Model: order-3 clustered
local polynomials, tree selection. Both solvers start from the clamped pseudoinverse.

Printed figures: mean residual of eq. 2.36 (model residual, mm) for each solver, mean true tip
error when the answers are played on the simulated robot, wall time and the speed ratio.
Goal: batched residual <= SLSQP residual, batched >= 50x faster.

    python benchmarks/bench_inverse.py [--clusters K] [--seed S]
"""

import argparse
import time

import numpy as np

from host.learn import LocalPolynomialKinematics, tip_errors
from host.sim.module import PneumaticModule


def model_residual(model, targets, inputs, labels):
    """||W_ik^T b(x) - target|| of the polynomial each answer was solved on (eq. 2.36), mm."""
    _, inverse_basis = model._bases()
    x = model.scaling_.scale(inputs)
    residual = np.empty(len(targets))
    for k, cluster in enumerate(model.clusters_):
        rows = labels == k
        if rows.any():
            predicted = inverse_basis(x[rows]) @ cluster.inverse_weights
            residual[rows] = tip_errors(targets[rows], predicted)
    return residual


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clusters", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    robot = PneumaticModule()
    digits = rng.integers(0, robot.max_digit + 1, size=(8000, 3)).astype(float)
    shapes = robot.tip(digits) + rng.normal(scale=0.5, size=(8000, 3))
    train, test = slice(0, 5600), slice(5600, None)
    model = LocalPolynomialKinematics(n_clusters=args.clusters, order=3, random_state=args.seed)
    model.fit(digits[train], shapes[train])
    targets = shapes[test]
    print(f"data: 8000 samples of the simulated module, 5600 train / {len(targets)} targets; "
          f"{args.clusters} clusters, order 3, tree selection")

    results = {}
    for solver in ("batched", "slsqp"):
        model.set_params(ik_solver=solver)
        start = time.perf_counter()
        inputs, labels = model.inverse(targets, return_cluster=True)
        elapsed = time.perf_counter() - start
        residual = model_residual(model, targets, inputs, labels)
        results[solver] = (elapsed, residual.mean())
        true_error = tip_errors(targets, robot.tip(inputs))
        print(f"{solver:8s} time {elapsed:8.3f} s  mean model residual {residual.mean():.9f} mm  "
              f"(median {np.median(residual):.3g})  mean tip error on robot {true_error.mean():.4f} mm")
    (t_batched, r_batched), (t_slsqp, r_slsqp) = results["batched"], results["slsqp"]
    print(f"residual batched - SLSQP: {r_batched - r_slsqp:+.3e} mm "
          f"({'equal or better' if r_batched <= r_slsqp else 'WORSE'}); "
          f"speed ratio SLSQP / batched: {t_slsqp / t_batched:.1f}x")


if __name__ == "__main__":
    main()
