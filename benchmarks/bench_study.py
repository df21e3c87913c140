"""Full order x cluster study: clusters 1..16 x orders 1..6 x 10 random 70/30 splits on 8000 grid
samples of the simulated pneumatic module (0.7 mm tracker noise). Goal: under 10 minutes on 2 cores.

    python benchmarks/bench_study.py [--n-jobs 2] [--out DIR]

Prints the wall time, the per-fit time and the pick of the normalised combined criterion.
"""
import argparse
import os
import tempfile
import time
from pathlib import Path

from host.plans import permutation_grid
from host.sim import PneumaticModule, SimulatedTracker, digit_span_to_pa
from host.study import run_study, write_outputs

GOAL_S = 600.0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--out", default=None, help="folder for study.csv/md/png (default: temporary)")
    args = parser.parse_args()

    robot = PneumaticModule()
    U = permutation_grid(robot.input_low, robot.input_high, 20, integer=True)
    S = SimulatedTracker(robot, 0.7, seed=0).measure(U)
    start = time.perf_counter()
    result = run_study(U, S, range(1, 17), range(1, 7), n_splits=10, seed=0,
                       input_unit_to_pa=float(digit_span_to_pa(1.0)), n_jobs=args.n_jobs)
    wall = time.perf_counter() - start
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_study_"))
    paths = write_outputs(result, out, "digits")

    ok = [r for r in result.rows if r["status"] == "ok"]
    failed = {(r["clusters"], r["order"]) for r in result.rows if r["status"] != "ok"}
    pick = result.pick
    print(f"samples: {len(U)}; fits: {len(result.rows)} ({len(ok)} ok, "
          f"{len(failed)} combinations with clusters that cannot be formed)")
    print(f"cores visible: {os.cpu_count()}; n_jobs: {args.n_jobs}")
    print(f"wall time: {wall:.1f} s (goal {GOAL_S:.0f} s: {'met' if wall <= GOAL_S else 'NOT met'})")
    print(f"mean fit time per combination and split: {sum(r['fit_s'] for r in ok) / len(ok):.2f} s")
    print(f"pick: {pick['clusters']} clusters, order {pick['order']}: forward "
          f"{pick['fwd_val_mm_mean']:.3f} ± {pick['fwd_val_mm_std']:.3f} mm, inverse "
          f"{pick['inv_val_pa_mean']:.1f} ± {pick['inv_val_pa_std']:.1f} Pa")
    best_fwd = min((e for e in result.summary if e["status"] == "ok"), key=lambda e: e["fwd_val_mm_mean"])
    best_inv = min((e for e in result.summary if e["status"] == "ok"), key=lambda e: e["inv_val_mean"])
    print(f"best forward: {best_fwd['clusters']} clusters, order {best_fwd['order']} "
          f"({best_fwd['fwd_val_mm_mean']:.3f} mm); best inverse: {best_inv['clusters']} clusters, "
          f"order {best_inv['order']} ({best_inv['inv_val_pa_mean']:.1f} Pa)")
    for kind, path in paths.items():
        print(f"{kind}: {path}")


if __name__ == "__main__":
    main()
