"""`host play`: a trajectory open loop on a board, measured by a tracker, into a run folder."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from host.cli.board import (add_rig_arguments, add_simulated_rig_arguments, board_image,
                            load_model_and_id, open_rig)
from host.cli.bringup import board_command
from host.cli.common import (TRAJECTORY_SHAPES, CommandError, add_trajectory_shape_arguments,
                             outside_threshold_mm, positive_int, trajectory_shape_from_args)
from host.firmware_constants import DEFAULT_DWELL_MS  # the board's, when a load gives none


def trajectory_from_args(args, command="host play"):
    """The Trajectory to play: a shape from the trajectory flags, or the x,y,z rows of a CSV."""
    from host.playback import Trajectory
    if args.trajectory in TRAJECTORY_SHAPES:
        targets, parameters = trajectory_shape_from_args(command, args.trajectory, args)
        return Trajectory(args.trajectory, targets, args.trajectory, parameters)
    from host.data import load_dataset
    path = Path(args.trajectory)
    if not path.exists():
        raise CommandError(f"{path}: not a trajectory shape ({', '.join(TRAJECTORY_SHAPES)}) nor a targets CSV file")
    targets = load_dataset(path, columns="outputs").outputs
    if targets.shape[1] != 3:
        raise CommandError(f"{path}: the board plays one tracked point (x, y, z), the file has "
                           f"{targets.shape[1] // 3}")
    return Trajectory(path.stem, targets)


def host_solution(estimator, targets, limits):
    """The host's full inverse: integer digits within the board's limits, the model's clusters
    and its predicted tip error at those digits."""
    inputs, clusters = estimator.inverse(targets, return_cluster=True)
    digits = np.clip(np.round(inputs), 0, np.asarray(limits, dtype=float))
    clamped = np.any(np.round(inputs) != digits, axis=1)
    predicted = np.linalg.norm(estimator.predict(digits) - targets, axis=1)
    return digits.astype(int), clusters, predicted, clamped


def dry_run(args, trajectory, estimator, image, metadata, limits, run):
    """Predictions of every mode, before anything moves: printed and written to dry_run.csv."""
    from host.board_model import BoardReference
    outside_mm = outside_threshold_mm(metadata)
    rows = []
    for mode in modes_of(args):
        if mode == "standalone":
            answer = BoardReference(image).inverse(trajectory.targets, limits)
            digits, clusters = answer.digits.astype(int), answer.cluster.astype(int)
            predicted, clamped = answer.predicted_error_mm.astype(float), answer.clamped
        else:
            digits, clusters, predicted, clamped = host_solution(estimator, trajectory.targets, limits)
        outside = predicted > outside_mm
        print(f"{trajectory.name} {mode}: {len(digits)} points, predicted error "
              f"{np.nanmean(predicted):.2f} mm mean, {np.nanmax(predicted):.2f} max; "
              f"{int(clamped.sum())} clamped, {int(outside.sum())} outside the trained workspace "
              f"(predicted error > {outside_mm:.2f} mm)")
        for i in np.flatnonzero(clamped | outside)[:10]:
            print(f"  point {i} {np.round(trajectory.targets[i], 1).tolist()}: digits "
                  f"{digits[i].tolist()}, predicted {predicted[i]:.2f} mm"
                  f"{', clamped' if clamped[i] else ''}{', outside' if outside[i] else ''}")
        for i in range(len(digits)):
            rows.append([mode, i, *trajectory.targets[i], *digits[i], clusters[i], predicted[i],
                         int(clamped[i]), int(outside[i])])
    names = (["mode", "index", "tx", "ty", "tz"] + [f"u{i}" for i in range(len(limits))]
             + ["cluster", "predicted_error_mm", "clamped", "outside"])
    with open(run / "dry_run.csv", "w") as handle:
        handle.write(",".join(names) + "\n")
        for row in rows:
            handle.write(",".join(str(v) for v in row) + "\n")
    print(f"wrote {run / 'dry_run.csv'} (nothing moved)")


def modes_of(args):
    return ("standalone", "streamed") if args.mode == "both" else (args.mode,)


def open_play_tracker(args, rig, command="host play"):
    """The tracker, read once: one that cannot measure stops the command before anything moves
    (one line naming --tracker)."""
    from host.tracking.base import TrackerError
    from host.tracking.select import open_tracker
    spec = args.tracker or ("sim" if rig is not None else None)
    if spec is None:
        raise CommandError(f"{command} needs a live tracker: --tracker sim (with --virtual), "
                           "rig:SOCKET or aurora[:...]")
    try:
        tracker = open_tracker(spec, rig.tracker if rig is not None else None)
        tracker.read()
    except TrackerError as error:
        raise CommandError(f"--tracker {spec}: {' '.join(str(error).split())}") from None
    return tracker


def _check_against_board(args, trajectory, info):
    """What only the board's Info can refuse, before anything moves or is written."""
    if args.dwell_ms > info.max_dwell_ms:
        raise CommandError(f"--dwell-ms {args.dwell_ms}: above the board's maximum dwell "
                           f"(Info.max_dwell_ms {info.max_dwell_ms} ms)")
    listed = len(trajectory.targets) if trajectory.shape == "waypoints" else 0
    if "standalone" in modes_of(args) and listed > info.waypoint_capacity:
        raise CommandError(f"{args.trajectory}: {listed} waypoints; the board holds at most "
                           f"{info.waypoint_capacity} (Info.waypoint_capacity; play it --mode "
                           "streamed, or split it)")


def _detach(args, client, trajectory, image, info):
    """--detach: load the trajectory, start it standalone and return; the board plays it on."""
    from host.playback import load_standalone
    if image is not None and info.model_id != image.model_id:
        print(f"uploading model {image.model_id.hex()} ({len(image.data)} bytes)")
        client.upload_model(image.data, image.model_id)
    status = load_standalone(client, trajectory, args.dwell_ms)
    client.play()
    port = f" --port {args.port}" if args.port else ""
    print(f"{trajectory.name}: the board plays {status.point_count} points standalone, dwell "
          f"{args.dwell_ms} ms, and goes on without this host (host status{port} shows it; "
          f"host vent{port} or host estop{port} stops it)")


@board_command
def cmd_play(args):
    from host.playback import (PlaybackProgress, PointsFile, play_standalone, play_streamed,
                               plot_played, report_markdown, summarize)
    from host.rig.valve_session import Stopped, valve_session
    from host.runs import check_run_folder, new_run_folder, versions
    from host.tracking.base import TrackerError

    if args.trajectory == "stored":
        from host.cli.stored import cmd_play_stored
        return cmd_play_stored(args)
    if args.dwell_ms is None:
        args.dwell_ms = DEFAULT_DWELL_MS
    trajectory = trajectory_from_args(args)
    if args.detach:
        if args.mode != "standalone" or args.dry_run or args.virtual:
            raise CommandError("--detach starts a standalone playback on a board that stays up "
                               "(--port, or the Due): not with --mode streamed or both, "
                               "--dry-run or --virtual")
        if args.out is not None:
            raise CommandError("--detach measures nothing, so it writes no run folder: leave out --out")
    elif args.out is None:
        raise CommandError("--out RUN is required (the run folder; --detach writes none)")
    if "streamed" in modes_of(args) and args.model is None:
        raise CommandError("--mode streamed needs --model MODEL: the host solves every target with it")
    if args.dry_run and args.model is None:
        raise CommandError("--dry-run needs --model MODEL to predict with")
    if args.out is not None:
        check_run_folder(args.out)
    estimator = image = None
    metadata = {}
    if args.model is not None:
        estimator, model_id, metadata = load_model_and_id(args.model)
        image = board_image(args.model)
    with open_rig(args, heartbeat=not args.detach) as (client, rig):
        info = client.info()
        limits = list(info.max_digit)
        _check_against_board(args, trajectory, info)
        if args.dry_run:
            dry_run(args, trajectory, estimator, image, metadata, limits, new_run_folder(args.out))
            return
        run = points_file = tracker = None
        try:
            tracker = None if args.detach else open_play_tracker(args, rig)
            with valve_session(client, "host play", time_scale=client.time_scale) as valves:
                if args.detach:
                    _detach(args, client, trajectory, image, info)
                    valves.keep_outputs("the board plays the trajectory standalone")
                    return
                if image is not None and info.model_id != image.model_id:
                    print(f"uploading model {image.model_id.hex()} ({len(image.data)} bytes)")
                    info = client.upload_model(image.data, image.model_id)
                time_scale = client.time_scale
                if valves.lease_ms is not None:
                    print(f"link timeout {valves.lease_ms} board ms for this run "
                          f"({valves.lease_ms / time_scale:.0f} ms real at time scale "
                          f"{time_scale:g}; a lease the board ends by itself, the configured "
                          f"{valves.configured_ms} ms returns after)")
                run = new_run_folder(args.out)
                record = {"trajectory": args.trajectory, "points": len(trajectory.targets),
                          "dwell_ms": args.dwell_ms, "modes": list(modes_of(args)),
                          "board": {"board_id": info.board_id, "firmware": info.firmware_version,
                                    "protocol": info.protocol_version, "max_digit": limits,
                                    "link_timeout_ms": valves.configured_ms,
                                    "link_timeout_ms_during_run": valves.lease_ms or valves.configured_ms},
                          "model_id": info.model_id.hex(), "model_file": args.model,
                          "time_scale": time_scale, "tracker": args.tracker or "sim",
                          "seed": args.seed, "robot": rig.robot_name if rig is not None else None,
                          "noise_mm": rig.noise_mm if rig is not None else None,
                          "versions": versions()}
                (run / "run.json").write_text(json.dumps(record, indent=1))
                points_file = PointsFile(run / "points.csv", len(limits))
                played, results = {}, {}
                for mode in modes_of(args):
                    with PlaybackProgress(trajectory, mode, disable=args.no_progress) as progress:
                        if mode == "standalone":
                            with valves.standalone():
                                points = play_standalone(client, tracker, trajectory, args.dwell_ms,
                                                         time_scale, points_file, on_point=progress)
                        else:
                            digits, clusters, predicted, clamped = host_solution(
                                estimator, trajectory.targets, limits)
                            points = play_streamed(client, tracker, trajectory, digits, args.dwell_ms,
                                                   time_scale, clusters, predicted, clamped,
                                                   points_file, on_point=progress)
                    played[mode] = points
                    results[(trajectory.name, mode)] = summary = summarize(points)
                    print(f"{trajectory.name} {mode}: {summary['measured']} of {summary['points']} "
                          f"points measured, tip error {summary.get('mean_mm', float('nan')):.2f} ± "
                          f"{summary.get('std_mm', float('nan')):.2f} mm (max "
                          f"{summary.get('max_mm', float('nan')):.2f})")
        except Stopped as stop:
            if points_file is not None:
                stop.outcome = f"{stop.outcome}; {run / 'points.csv'} keeps the points measured"
            raise
        except TrackerError as error:
            raise CommandError(f"--tracker {args.tracker or 'sim'}: {error} (the valves were vented"
                               + (f"; {run / 'points.csv'} keeps the points measured)" if run else ")")) from None
        finally:
            if points_file is not None:
                points_file.close()
            if tracker is not None and tracker is not (rig.tracker if rig is not None else None):
                tracker.close()
    header = [f"# Open-loop playback: {trajectory.name}",
              "", f"Model {record['model_id']}, dwell {args.dwell_ms} ms, board {info.board_id} "
              f"(firmware {info.firmware_version}), time scale {time_scale:g}."]
    (run / "report.md").write_text(report_markdown(results, header))
    plot_played(trajectory.name, played, run / f"{trajectory.name}.png")
    record["results"] = {f"{name} {mode}": s for (name, mode), s in results.items()}
    (run / "run.json").write_text(json.dumps(record, indent=1))
    print(f"run folder: {run} (report.md, points.csv, {trajectory.name}.png, run.json)")


def register(sub):
    from host.simulated_rig import DEFAULT_TIME_SCALE
    from host.tracking.select import TRACKER_HELP, tracker_spec
    p = sub.add_parser("play", help="play a trajectory open loop on a board and measure it",
                       description="Play a line, circle or figure-8 (thesis eq. 4.3-4.5, the host "
                       "trajectory flags) or the x,y,z rows of a targets CSV open loop. standalone: "
                       "the board inverts and plays it itself (it does not need the host); "
                       "streamed: the host solves every target with the full model and sends the "
                       "digits. After each point's dwell the tracker's steady tip is recorded. "
                       "Writes RUN/points.csv (point by point), report.md (thesis Table 4.4 layout), "
                       "a PNG per trajectory (Figures 4.31-4.33 style) and run.json. `host play "
                       "stored` plays the trajectory the board stores (host boot-trajectory store) "
                       "from point 0, standalone, after its vented rest: a playback running from "
                       "power-up is stopped first. Ending: "
                       "Ctrl-C (exit 130), SIGTERM (143), host estop or host vent from another "
                       "terminal (2) stop the playback, standalone too, and vent; SIGHUP (the "
                       "terminal went away, 129) vents a streamed playback but leaves a standalone "
                       "one playing, as does a host that dies (kill -9); --detach starts a "
                       "standalone playback and returns, leaving it playing. Refused before anything "
                       "moves (exit 2): no run folder at all; stopped later: the folder keeps the "
                       "points measured.")
    p.add_argument("trajectory", metavar="TRAJECTORY", help="line, circle, lemniscate, a CSV of "
                   "x,y,z targets, or stored (what the board stores: its own dwell and rest)")
    add_trajectory_shape_arguments(p)
    p.add_argument("--model", metavar="MODEL", help="a model file: uploaded first for standalone "
                   "(unless the board runs it), solved with for streamed")
    p.add_argument("--mode", choices=("standalone", "streamed", "both"), default="standalone")
    p.add_argument("--dwell-ms", type=positive_int, default=None, metavar="MS",
                   help=f"hold of each point, board milliseconds (default {DEFAULT_DWELL_MS})")
    p.add_argument("--tracker", type=tracker_spec, metavar="SPEC", help=TRACKER_HELP + " (default "
                   "sim with --virtual)")
    p.add_argument("--dry-run", action="store_true", help="no motion: print and write the predicted "
                   "digits, clamped points, points outside the trained workspace and the predicted error")
    p.add_argument("--detach", action="store_true", help="start the trajectory standalone and "
                   "return at once, leaving the board playing it (nothing measured, no --out); "
                   "host vent or host estop stops it")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", metavar="RUN", help="the run folder (new or empty; made with its "
                   "parents); required unless --detach")
    add_rig_arguments(p, virtual_time_scale=DEFAULT_TIME_SCALE)
    add_simulated_rig_arguments(p)
    p.set_defaults(func=cmd_play)
