"""Fit of 14 cubic clusters on 5600 samples: time and peak memory; neighbourhood comparison.

Robot: the simulated silicone module (host.sim.module.PneumaticModule), 8000 random integer digit
triples (seeded), tracker noise sigma 0.5 mm per axis (--noise), 5600 train / 2400 validation.
Peak memory is the tracemalloc peak of the fit (Python and numpy allocations; memory that compiled
sklearn code takes straight from malloc is not traced), the process's maximum RSS is printed too.

With --neighbourhood the same model is also fitted with neighbourhood=True and the forward and
inverse validation errors of both are printed (errors against the noiseless robot tip, mm).

    python benchmarks/bench_fit.py [--neighbourhood] [--seed S] [--noise MM]
"""

import argparse
import resource
import time
import tracemalloc

import numpy as np

from host.learn import LocalPolynomialKinematics, tip_errors
from host.sim.module import PneumaticModule


def validation_errors(model, robot, digits, true_shapes):
    forward = tip_errors(true_shapes, model.predict(digits)).mean()
    inverse = {select: tip_errors(true_shapes, robot.tip(model.inverse(true_shapes, select=select))).mean()
               for select in ("tree", "min")}
    return forward, inverse


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--neighbourhood", action="store_true", help="also compare neighbourhood=True")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noise", type=float, default=0.5, help="tracker sigma per axis, mm")
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    robot = PneumaticModule()
    digits = rng.integers(0, robot.max_digit + 1, size=(8000, 3)).astype(float)
    true_shapes = robot.tip(digits)
    shapes = true_shapes + rng.normal(scale=args.noise, size=true_shapes.shape)
    train, test = slice(0, 5600), slice(5600, None)

    variants = [False, True] if args.neighbourhood else [False]
    for neighbourhood in variants:
        model = LocalPolynomialKinematics(n_clusters=14, order=3, neighbourhood=neighbourhood,
                                          random_state=args.seed)
        tracemalloc.start()
        start = time.perf_counter()
        model.fit(digits[train], shapes[train])
        elapsed = time.perf_counter() - start
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(f"neighbourhood={neighbourhood}: fit 14 cubic clusters on 5600 samples in "
              f"{elapsed:.3f} s, peak memory {peak / 2**20:.1f} MiB, "
              f"training samples used {sum(c.n_samples for c in model.clusters_)}, "
              f"tree nodes {model.tree_.n_nodes}, process max RSS "
              f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
        if args.neighbourhood:
            forward, inverse = validation_errors(model, robot, digits[test], true_shapes[test])
            print(f"    validation (2400): forward {forward:.4f} mm, inverse tree {inverse['tree']:.4f} mm, "
                  f"inverse min {inverse['min']:.4f} mm")


if __name__ == "__main__":
    main()
