"""Acceptance figures against the thesis on the simulated robots, full size (10 splits).

    python benchmarks/bench_acceptance.py [--n-jobs 2]

1. BHA (one segment) noise-free: forward validation error, one cluster, orders 3..6 (thesis Fig. 4.1).
2. BHA with noise sigma so 94% lie within 6 mm per axis: Table 4.1 combinations, random and
   permutation data, forward and inverse validation errors, against the noise-only floor.
3. Open-loop circles through the noise-free BHA (thesis Figs 4.4-4.5).
4. Pneumatic module, 8000 grid samples, 0.7 mm noise: the demo (study pick, line, circle, figure-8).
"""
import argparse
import tempfile

import numpy as np

from host.learn import LocalPolynomialKinematics
from host.pipeline import run_demo
from host.plans import permutation_grid, uniform_random
from host.sim import BHASegment, SimulatedTracker, sigma_for_fraction_within
from host.study import run_study, split_indices
from host.trajectory import circle

TABLE_4_1 = {  # data: [(clusters, order, thesis forward mm, thesis inverse mm)]
    "random": [(1, 3, 4.81, 6.96), (2, 3, 4.81, 7.04)],
    "permutation": [(1, 4, 4.77, 6.84), (2, 3, 4.77, 7.07), (3, 3, 4.79, 7.00)],
}
THESIS_CIRCLES = {("random", 1, 3): 0.3264, ("random", 2, 3): 1.1987,
                  ("permutation", 1, 4): 0.2863, ("permutation", 2, 3): 0.6454}
CIRCLES = [((0.0, 0.0, 350.0), 60.0), ((0.0, 0.0, 400.0), 40.0), ((0.0, 0.0, 300.0), 40.0),
           ((30.0, 0.0, 380.0), 30.0)]


def bha_inputs(robot, plan):
    if plan == "random":
        return uniform_random(robot.input_low, robot.input_high, 8000, seed=0)
    return permutation_grid(robot.input_low, robot.input_high, 20)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-jobs", type=int, default=2)
    args = parser.parse_args()
    robot = BHASegment()
    sigma = sigma_for_fraction_within(6.0, 0.94)

    print("== 1. BHA noise-free, permutation grid 8000, one cluster, 10 splits")
    U = bha_inputs(robot, "permutation")
    clean = run_study(U, robot.tip(U), [1], [3, 4, 5, 6], n_splits=10, n_jobs=args.n_jobs, progress=False)
    for e in clean.summary:
        print(f"order {e['order']}: forward validation {e['fwd_val_mm_mean']:.3g} ± "
              f"{e['fwd_val_mm_std']:.2g} mm, inverse {e['inv_val_mean']:.3g} mm")

    print(f"\n== 2. BHA with noise sigma {sigma:.4f} mm per axis (94% within 6 mm), 10 splits")
    noise = SimulatedTracker(robot, sigma, seed=0).measure(U) - robot.tip(U)
    print(f"noise alone: mean |n| measured {np.linalg.norm(noise, axis=1).mean():.3f} mm, "
          f"theory sigma*sqrt(8/pi) = {sigma * np.sqrt(8 / np.pi):.3f} mm; fraction within 6 mm per "
          f"axis {np.mean(np.abs(noise) < 6):.4f}")
    models = {}
    for plan, rows in TABLE_4_1.items():
        U = bha_inputs(robot, plan)
        S = SimulatedTracker(robot, sigma, seed=0).measure(U)
        result = run_study(U, S, [1, 2, 3], [2, 3, 4], n_splits=10, n_jobs=args.n_jobs, progress=False)
        by = {(e["clusters"], e["order"]): e for e in result.summary}
        best = min((e for e in result.summary if e["status"] == "ok"), key=lambda e: e["fwd_val_mm_mean"])
        print(f"{plan}: best forward {best['fwd_val_mm_mean']:.3f} mm ({best['clusters']} cl., order "
              f"{best['order']}); within 10% of 4.8 mm: {abs(best['fwd_val_mm_mean'] - 4.8) <= 0.48}")
        for clusters, order, t_fwd, t_inv in rows:
            e = by[(clusters, order)]
            print(f"  {clusters} cl. order {order}: forward {e['fwd_val_mm_mean']:.3f} ± "
                  f"{e['fwd_val_mm_std']:.3f} mm (thesis {t_fwd}), inverse {e['inv_val_mean']:.3f} ± "
                  f"{e['inv_val_std']:.3f} mm (thesis {t_inv})")
        train, _ = split_indices(len(U), 0.7, 0, seed=0)
        for (p, clusters, order) in THESIS_CIRCLES:
            if p == plan:
                models[(p, clusters, order)] = LocalPolynomialKinematics(
                    n_clusters=clusters, order=order, random_state=0).fit(U[train], S[train])

    print("\n== 3. Open-loop circles through the noise-free BHA (models from split 0, noisy data)")
    for key, est in models.items():
        parts = []
        for centre, radius in CIRCLES:
            targets = circle(centre, radius)
            err = np.linalg.norm(robot.tip(est.inverse(targets)) - targets, axis=1)
            parts.append(f"c={centre[0]:g},{centre[1]:g},{centre[2]:g} r={radius:g}: "
                         f"{err.mean():.3f} ± {err.std():.3f}")
        print(f"{key[0]} {key[1]} cl. order {key[2]} (thesis {THESIS_CIRCLES[key]} mm): " + "; ".join(parts))

    print("\n== 4. Pneumatic module demo (8000 grid, 0.7 mm noise)")
    run_demo(out_root=tempfile.mkdtemp(prefix="bench_acceptance_"), n_jobs=args.n_jobs, progress=False)


if __name__ == "__main__":
    main()
