"""The demo job, the whole loop on the embedded default: the simulated pneumatic module ->
data -> study -> model -> the board's model image -> upload to the virtual Due -> line, circle
and figure-8 played open loop on the virtual Due (standalone: the board inverts them itself;
streamed: the host inverts them with the full model), measured by the simulated tracker -> a
report in the thesis' Table 4.4 layout.

Everything goes into ``<out_root>/<UTC timestamp>/``: data.csv, the study tables and plots,
model.json, firmware_model/compiled_in_model.cpp (the same model compiled in, for a firmware
build), points.csv, report.md, one PNG per trajectory (Figures 4.31-4.33 style) and run.json
with seed, versions, model id, board and errors.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass

import numpy as np

from host import trajectory
from host.data import Dataset, input_names, output_names, save_dataset
from host.learn import LocalPolynomialKinematics
from host.model_file import file_sha256, save_model
from host.plans import permutation_grid
from host.sim import PneumaticModule, SimulatedTracker, digit_span_to_pa
from host.study import markdown_table, run_study, split_indices, write_outputs


@dataclass(frozen=True)
class DemoConfig:
    levels: int
    noise_sigma_mm: float
    clusters: tuple
    orders: tuple  # at most 3: the board refines on the model's own polynomial up to order 3
    n_splits: int
    spacing_mm: float
    dwell_ms: int


FULL = DemoConfig(levels=20, noise_sigma_mm=0.7, clusters=(1, 2, 4, 8), orders=(2, 3), n_splits=3,
                  spacing_mm=4.0, dwell_ms=5000)
QUICK = DemoConfig(levels=10, noise_sigma_mm=0.7, clusters=(1, 2), orders=(2, 3), n_splits=2,
                   spacing_mm=12.0, dwell_ms=2000)
# How the board inverts: the tree leaf's two leading clusters, each refined two iterations and
# judged by the polynomial of the region it lands in, then quantisation-aware digits (about
# 140,000 Cortex-M3 instructions); the host's streamed inverse uses the same model in full.
BOARD_OPTIONS = dict(n_candidates=2, refine=True, quantize=True, refine_iterations=2)
# The virtual Due's clock runs 50 times real time (a 5 s dwell in 0.1 s); the link timeout is
# leased to last a quarter second of real time (host.rig.link_timeout), as host play does.
TIME_SCALE = 50.0

# Inside the simulated module's workspace (rest tip at z = -150 mm, full elongation z = -228 mm);
# the same parameters go to host.trajectory and to the board's trajectory generator.
SPACING_MM = 4.0
DEMO_TRAJECTORIES = {
    "line": dict(start=(-40.0, -20.0, -175.0), direction=(80.0, 40.0, -10.0)),
    "circle": dict(centre=(0.0, 0.0, -185.0), radius=40.0, rotation_x_deg=10.0),
    "lemniscate": dict(centre=(0.0, 0.0, -185.0), radius=55.0, rotation_x_deg=10.0),
}


def demo_targets(name):
    """The host's points of a demo trajectory (the board generates the same from the parameters)."""
    return trajectory.TRAJECTORIES[name](spacing=SPACING_MM, **DEMO_TRAJECTORIES[name])


def drive_open_loop(model, robot, targets, integer_inputs=True):
    """Inverse model -> (rounded, clipped) inputs -> noise-free robot; returns inputs, reached, errors."""
    U = model.inverse(targets)
    if integer_inputs:
        U = np.clip(np.round(U), robot.input_low, robot.input_high)
    reached = robot.tip(U)
    return U, reached, np.linalg.norm(reached - targets, axis=1)


def run_demo(out_root="runs", quick=False, seed=0, n_jobs=-1, progress=True, echo=print,
             binary=None):
    """Run the demo; returns the run summary dict (also written to run.json)."""
    from host.board_model import build_image
    from host.board_model.c_source import write_c_source
    from host.playback import PlaybackProgress, PointsFile, Trajectory, play_standalone, \
        play_streamed, plot_played, report_markdown, summarize
    from host.rig.client import RigClient
    from host.rig.valve_session import valve_session
    from host.runs import timestamped_folder, versions
    from host.simulated_rig import SimulatedRig

    config = QUICK if quick else FULL
    started = time.perf_counter()
    folder = timestamped_folder(out_root)
    robot = PneumaticModule()

    U = permutation_grid(robot.input_low, robot.input_high, config.levels, integer=True)
    S = SimulatedTracker(robot, config.noise_sigma_mm, seed=seed).measure(U)
    data_path = folder / "data.csv"
    save_dataset(Dataset(inputs=U, outputs=S, input_names=input_names(3), output_names=output_names(1),
                         integer_inputs=True, input_unit="digits",
                         comments=["simulated robot: module; inputs: valve digits; tip in mm",
                                   f"plan: grid {config.levels} levels; noise sigma per axis: "
                                   f"{config.noise_sigma_mm} mm; seed: {seed}"]), data_path)
    echo(f"data: {len(U)} grid samples, noise {config.noise_sigma_mm} mm -> {data_path}")

    study = run_study(U, S, config.clusters, config.orders, n_splits=config.n_splits, seed=seed,
                      input_unit_to_pa=float(digit_span_to_pa(1.0)), n_jobs=n_jobs, progress=progress)
    study_paths = write_outputs(study, folder / "study", "digits")
    if study.pick is None:
        raise ValueError("demo study: no combination could be fitted")
    pick = study.pick
    echo(markdown_table(study, "digits"))

    train, _ = split_indices(len(U), 0.7, 0, seed)
    model = LocalPolynomialKinematics(n_clusters=pick["clusters"], order=pick["order"],
                                      random_state=seed, **BOARD_OPTIONS).fit(U[train], S[train])
    model_path = folder / "model.json"
    model_id = save_model(model, model_path, metadata={
        "input_names": input_names(3), "output_names": output_names(1), "input_unit": "digits",
        "input_low": U[train].min(axis=0).tolist(), "input_high": U[train].max(axis=0).tolist(),
        "data_file": str(data_path), "data_sha256": file_sha256(data_path), "seed": seed,
        "train_fraction": 0.7})
    image = build_image(model, model_id)
    (folder / "firmware_model").mkdir()
    c_path = write_c_source(image, folder / "firmware_model", [f"the demo's model, {model_path.name}"])
    echo(f"model {model_id}: {pick['clusters']} cluster(s), order {pick['order']}; board image "
         f"{len(image.data)} bytes -> {c_path}")
    for note in image.notes:
        echo(f"  {note}")

    trajectories = [Trajectory(name, trajectory.TRAJECTORIES[name](spacing=config.spacing_mm, **p),
                               name, dict(p, spacing=config.spacing_mm))
                    for name, p in DEMO_TRAJECTORIES.items()]
    results, played = {}, {}
    with SimulatedRig(robot.tip, robot_name="host.sim.module:PneumaticModule",
                      noise_mm=config.noise_sigma_mm, time_scale=TIME_SCALE, seed=seed,
                      binary=binary) as rig, \
            RigClient(rig.port, time_scale=TIME_SCALE, heartbeat=True) as client, \
            valve_session(client, "host demo", time_scale=TIME_SCALE) as valves:
        link_timeout_ms = valves.lease_ms or valves.configured_ms
        info = client.upload_model(image.data, image.model_id)
        echo(f"uploaded to the virtual Due ({info.board_id}, firmware {info.firmware_version}): "
             f"it runs model {info.model_id.hex()}")
        points_file = PointsFile(folder / "points.csv", info.channel_count)
        limits = list(info.max_digit)
        try:
            for path in trajectories:
                played[path.name] = {}
                with PlaybackProgress(path, "standalone", disable=not progress) as bar, \
                        valves.standalone():
                    played[path.name]["standalone"] = play_standalone(
                        client, rig.tracker, path, config.dwell_ms, TIME_SCALE, points_file,
                        on_point=bar)
                inputs, clusters = model.inverse(path.targets, return_cluster=True)
                digits = np.clip(np.round(inputs), 0, limits).astype(int)
                predicted = np.linalg.norm(model.predict(digits) - path.targets, axis=1)
                with PlaybackProgress(path, "streamed", disable=not progress) as bar:
                    played[path.name]["streamed"] = play_streamed(
                        client, rig.tracker, path, digits, config.dwell_ms, TIME_SCALE, clusters,
                        predicted, points_file=points_file, on_point=bar)
                for mode, points in played[path.name].items():
                    results[(path.name, mode)] = summarize(points)
        finally:
            points_file.close()

    echo("open loop on the virtual Due, tip error measured by the simulated tracker (mm):")
    for (name, mode), summary in results.items():
        echo(f"  {name:10s} {mode:10s} {summary['measured']:3d} points: {summary['mean_mm']:.2f} ± "
             f"{summary['std_mm']:.2f} (max {summary['max_mm']:.2f})")
    for name, modes in played.items():
        plot_played(name, modes, folder / f"{name}.png")
    header = ["# Demo: the whole loop on the simulated module",
              "", f"Model {model_id} ({pick['clusters']} cluster(s), order {pick['order']}, trained "
              f"on {len(train)} of {len(U)} grid samples with {config.noise_sigma_mm} mm noise), "
              f"dwell {config.dwell_ms} ms, virtual Due at {TIME_SCALE:g} x real time."]
    report = folder / "report.md"
    report.write_text(report_markdown(results, header))
    summary = {"seed": seed, "quick": quick, "versions": versions(), "model_id": model_id,
               "model_file": str(model_path), "data": str(data_path), "report": str(report),
               "robot": {"name": "module", "max_digit": robot.max_digit},
               "noise_sigma_mm": config.noise_sigma_mm, "grid_levels": config.levels,
               "board": {"board_id": info.board_id, "firmware": info.firmware_version,
                         "max_digit": limits, "link_timeout_ms": link_timeout_ms,
                         "time_scale": TIME_SCALE, "image_bytes": len(image.data)},
               "study": {"clusters": list(config.clusters), "orders": list(config.orders),
                         "n_splits": config.n_splits,
                         "files": {k: str(v) for k, v in study_paths.items()},
                         "pick": {"clusters": pick["clusters"], "order": pick["order"],
                                  "forward_val_mm": pick["fwd_val_mm_mean"],
                                  "inverse_val_digits": pick["inv_val_mean"],
                                  "inverse_val_pa": pick["inv_val_pa_mean"]}},
               "trajectories": {f"{name} {mode}": s for (name, mode), s in results.items()},
               "wall_s": time.perf_counter() - started}
    (folder / "run.json").write_text(json.dumps(summary, indent=2))
    echo(f"report: {report} (run folder {folder}, {summary['wall_s']:.0f} s)")
    return summary
