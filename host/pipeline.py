"""The demo job: simulated pneumatic module -> data -> study -> model -> open-loop trajectories.

Until the board loop exists this is the project's main end-to-end run. Everything goes into
``<out_root>/<UTC timestamp>/``: the data set, the study tables and plots, the model file, one
PNG per trajectory (targets vs reached) and ``run.json`` with seed, versions, model id and errors.
"""
from __future__ import annotations

import datetime as _dt
import json
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from host import trajectory
from host.data import Dataset, input_names, output_names, save_dataset
from host.learn import LocalPolynomialKinematics
from host.model_file import file_sha256, save_model
from host.plans import permutation_grid
from host.plots import plot_trajectory
from host.sim import PneumaticModule, SimulatedTracker, digit_span_to_pa
from host.study import markdown_table, run_study, split_indices, write_outputs


@dataclass(frozen=True)
class DemoConfig:
    levels: int
    noise_sigma_mm: float
    clusters: tuple
    orders: tuple
    n_splits: int


FULL = DemoConfig(levels=20, noise_sigma_mm=0.7, clusters=(1, 2, 4, 8), orders=(2, 3, 4), n_splits=3)
QUICK = DemoConfig(levels=10, noise_sigma_mm=0.7, clusters=(1, 2), orders=(2, 3), n_splits=2)

# Inside the simulated module's workspace (rest tip at z = -150 mm, full elongation z = -228 mm).
DEMO_TRAJECTORIES = {
    "line": lambda: trajectory.line((-40.0, -20.0, -175.0), (80.0, 40.0, -10.0)),
    "circle": lambda: trajectory.circle((0.0, 0.0, -185.0), 40.0, rotation_x_deg=10.0),
    "lemniscate": lambda: trajectory.lemniscate((0.0, 0.0, -185.0), 55.0, rotation_x_deg=10.0),
}


def drive_open_loop(model, robot, targets, integer_inputs=True):
    """Inverse model -> (rounded, clipped) inputs -> noise-free robot; returns inputs, reached, errors."""
    U = model.inverse(targets)
    if integer_inputs:
        U = np.clip(np.round(U), robot.input_low, robot.input_high)
    reached = robot.tip(U)
    return U, reached, np.linalg.norm(reached - targets, axis=1)


def _versions():
    import joblib
    import matplotlib
    import scipy
    import sklearn
    from importlib.metadata import PackageNotFoundError, version
    try:
        host_version = version("softarm-host")
    except PackageNotFoundError:  # running from a source tree without installing
        host_version = "not installed"
    return {"host": host_version, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "scikit-learn": sklearn.__version__,
            "joblib": joblib.__version__, "matplotlib": matplotlib.__version__}


def _run_folder(out_root):
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    folder = Path(out_root) / stamp
    suffix = 1
    while folder.exists():
        folder = Path(out_root) / f"{stamp}-{suffix}"
        suffix += 1
    folder.mkdir(parents=True)
    return folder


def run_demo(out_root="runs", quick=False, seed=0, n_jobs=-1, progress=True, echo=print):
    """Run the demo; returns the run summary dict (also written to run.json)."""
    config = QUICK if quick else FULL
    started = time.perf_counter()
    folder = _run_folder(out_root)
    robot = PneumaticModule()

    U = permutation_grid(robot.input_low, robot.input_high, config.levels, integer=True)
    S = SimulatedTracker(robot, config.noise_sigma_mm, seed=seed).measure(U)
    data_path = folder / "data.csv"
    save_dataset(Dataset(inputs=U, outputs=S, input_names=input_names(3), output_names=output_names(1),
                         integer_inputs=True,
                         comments=["simulated robot: module; inputs: valve digits; tip in mm",
                                   f"plan: grid {config.levels} levels; noise sigma per axis: "
                                   f"{config.noise_sigma_mm} mm; seed: {seed}"]), data_path)
    echo(f"data: {len(U)} grid samples, noise {config.noise_sigma_mm} mm -> {data_path}")

    to_pa = float(digit_span_to_pa(1.0))
    study = run_study(U, S, config.clusters, config.orders, n_splits=config.n_splits, seed=seed,
                      input_unit_to_pa=to_pa, n_jobs=n_jobs, progress=progress)
    study_paths = write_outputs(study, folder / "study", "digits")
    if study.pick is None:
        raise ValueError("demo study: no combination could be fitted")
    pick = study.pick
    echo(markdown_table(study, "digits"))

    train, _ = split_indices(len(U), 0.7, 0, seed)
    model = LocalPolynomialKinematics(n_clusters=pick["clusters"], order=pick["order"],
                                      random_state=seed).fit(U[train], S[train])
    model_path = folder / "model.json"
    model_id = save_model(model, model_path, metadata={
        "input_names": input_names(3), "output_names": output_names(1), "integer_inputs": True,
        "input_low": U[train].min(axis=0).tolist(), "input_high": U[train].max(axis=0).tolist(),
        "data_file": str(data_path), "data_sha256": file_sha256(data_path), "seed": seed,
        "train_fraction": 0.7})

    results = {}
    for name, make in DEMO_TRAJECTORIES.items():
        targets = make()
        _, reached, err = drive_open_loop(model, robot, targets)
        png = folder / f"trajectory_{name}.png"
        plot_trajectory(targets, reached, png,
                        f"{name}: {err.mean():.2f} ± {err.std():.2f} mm "
                        f"({pick['clusters']} cl., order {pick['order']})")
        results[name] = {"points": len(targets), "mean_mm": float(err.mean()),
                         "std_mm": float(err.std()), "max_mm": float(err.max()), "plot": str(png)}
        echo(f"{name:10s} {len(targets):4d} points: tip error {err.mean():.3f} ± {err.std():.3f} mm "
             f"(max {err.max():.3f}) -> {png}")

    summary = {"seed": seed, "quick": quick, "versions": _versions(), "model_id": model_id,
               "model_file": str(model_path), "data": str(data_path),
               "robot": {"name": "module", "max_digit": robot.max_digit},
               "noise_sigma_mm": config.noise_sigma_mm, "grid_levels": config.levels,
               "study": {"clusters": list(config.clusters), "orders": list(config.orders),
                         "n_splits": config.n_splits,
                         "files": {k: str(v) for k, v in study_paths.items()},
                         "pick": {"clusters": pick["clusters"], "order": pick["order"],
                                  "forward_val_mm": pick["fwd_val_mm_mean"],
                                  "inverse_val_digits": pick["inv_val_mean"],
                                  "inverse_val_pa": pick["inv_val_pa_mean"]}},
               "trajectories": results, "wall_s": time.perf_counter() - started}
    (folder / "run.json").write_text(json.dumps(summary, indent=2))
    echo(f"run folder: {folder} (model {model_id}, {summary['wall_s']:.1f} s)")
    return summary
