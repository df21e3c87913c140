#!/usr/bin/env python3
"""How close the board's own inverse comes to the host's, measured as a user would: data, a model
trained and uploaded by the CLI, line / circle / figure-8 played on the virtual Due standalone
(the board inverts) and streamed (the host inverts with the full model), the simulated tracker
measuring the tip (0.7 mm noise, averaged over each dwell's settled end).

Two plants: the default simulated module (memoryless), and the module with the calibrated
hysteresis and creep of host.sim.memory (a plant with memory, data taken in plan order), for
which the plant's own static map inverted exactly and rounded gives the floor a static model
can reach. Each order-3 model is also trained with an inverse order below it (--ik-order 1 and
2, refined on the forward polynomial), the board refining and judging on the forward polynomial
(image format 4); every row gives the mean and, beside it, the worst point (max).

    python3 benchmarks/bench_board_accuracy.py        # a few minutes; needs make firmware
"""
from __future__ import annotations

import csv
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from host.cli import main as host  # noqa: E402
from host.pipeline import DEMO_TRAJECTORIES  # noqa: E402

TIME_SCALE = "50"


def shape_flags(name):
    p = DEMO_TRAJECTORIES[name]
    if name == "line":
        return ["line", "--start", *map(str, p["start"]), "--direction", *map(str, p["direction"])]
    return [name, "--centre", *map(str, p["centre"]), "--radius", str(p["radius"]),
            "--rotation-x", str(p["rotation_x_deg"])]


def errors(points_csv):
    by_mode = {}
    with open(points_csv) as handle:
        for row in csv.DictReader(handle):
            if row["error_mm"]:
                by_mode.setdefault(row["mode"], []).append(float(row["error_mm"]))
    return {mode: np.array(values) for mode, values in by_mode.items()}


def play_all(work, model, label, robot_flags=()):
    print(f"\n{label}")
    print(f"  {'trajectory':12s} {'on board (max)':>21s} {'host streamed (max)':>21s} {'board/host':>10s}")
    for name in DEMO_TRAJECTORIES:
        run = work / f"{abs(hash(label))}-{name}"
        code = host(["play", *shape_flags(name), "--virtual", "--model", str(model), "--mode", "both",
                     "--time-scale", TIME_SCALE, "--out", str(run), *robot_flags])
        assert code == 0, name
        e = errors(run / "points.csv")
        board, streamed = e["standalone"], e["streamed"]
        print(f"  {name:12s} {board.mean():6.2f} ± {board.std():4.2f} ({board.max():5.2f}) "
              f"{streamed.mean():6.2f} ± {streamed.std():4.2f} ({streamed.max():5.2f}) "
              f"{board.mean() / streamed.mean():10.3f}")


def static_floor(robot_static, label):
    """The plant's own static map inverted exactly (fractional digits) and rounded; and the best of
    the 8 neighbouring digit vectors by that map (what quantisation-aware digits aim at)."""
    from host.trajectory import TRAJECTORIES
    from scipy.optimize import least_squares
    rows = []
    for name, p in DEMO_TRAJECTORIES.items():
        targets = TRAJECTORIES[name](spacing=4.0, **p)
        best_round, best_neighbour = [], []
        for t in targets:
            fit = least_squares(lambda u: robot_static(u[None])[0] - t, x0=np.full(3, 41.0),
                                bounds=(0, 82))
            u = fit.x
            best_round.append(np.linalg.norm(robot_static(np.round(u)[None])[0] - t))
            corners = np.array(np.meshgrid(*[[np.floor(v), np.ceil(v)] for v in u])).reshape(3, -1).T
            best_neighbour.append(np.min(np.linalg.norm(robot_static(corners) - t, axis=1)))
        rows.append((name, np.mean(best_round), np.mean(best_neighbour)))
    print(f"  {label}: exact static inverse rounded / best neighbour: " + ", ".join(
        f"{n} {a:.2f} / {b:.2f}" for n, a, b in rows) + " mm (noise-free)")


def main() -> int:
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        data, model = work / "module.csv", work / "module.json"
        assert host(["simulate", "module", "--levels", "20", "--noise", "0.7", "--out", str(data)]) == 0
        assert host(["train", str(data), "--clusters", "4", "--order", "3", "--candidates", "2",
                     "--quantize", "--out", str(model)]) == 0
        play_all(work, model, "default module, 4 clusters order 3 (the demo's pick)")
        model14 = work / "module14.json"
        assert host(["train", str(data), "--clusters", "14", "--order", "3", "--candidates", "2",
                     "--quantize", "--out", str(model14)]) == 0
        play_all(work, model14, "default module, 14 clusters order 3")
        for ik in (1, 2):
            model_ik = work / f"module14-ik{ik}.json"
            assert host(["train", str(data), "--clusters", "14", "--order", "3", "--ik-order", str(ik),
                         "--candidates", "2", "--refine", "--quantize", "--out", str(model_ik)]) == 0
            play_all(work, model_ik, f"default module, 14 clusters order 3 --ik-order {ik} --refine")

        plan, memory_data, memory_model = work / "grid.plan", work / "memory.csv", work / "memory.json"
        assert host(["plan", "grid", "--levels", "20", "--out", str(plan)]) == 0
        assert host(["plan", "simulate", str(plan), "--memory", "--no-progress", "--out",
                     str(memory_data)]) == 0
        assert host(["train", str(memory_data), "--clusters", "14", "--order", "3", "--candidates",
                     "4", "--quantize", "--out", str(memory_model)]) == 0
        play_all(work, memory_model, "module with hysteresis and creep, 14 clusters order 3",
                 ["--robot", "host.sim.memory:calibrated_module"])
        for ik in (1, 2):
            model_ik = work / f"memory-ik{ik}.json"
            assert host(["train", str(memory_data), "--clusters", "14", "--order", "3", "--ik-order",
                         str(ik), "--candidates", "4", "--refine", "--quantize", "--out",
                         str(model_ik)]) == 0
            play_all(work, model_ik, f"module with hysteresis and creep, 14 clusters order 3 "
                     f"--ik-order {ik} --refine", ["--robot", "host.sim.memory:calibrated_module"])
        from host.sim import PneumaticModule
        static_floor(PneumaticModule().tip, "the plant's static map")
    return 0


if __name__ == "__main__":
    sys.exit(main())
