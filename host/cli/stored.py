"""`host boot-trajectory show|clear|store` and `host play stored`: the trajectory the board keeps
in flash (protocol 2's stored trajectory, proto/README.md).

The board stores one trajectory: a plain one (a shape or a targets list, inverted by the board's
model point by point) or a learned one (a whole-digit command per point, from
`host learn-trajectory`: a file host.learned_trajectory reads), with a flag saying whether it
also plays standalone at power-up. A learned trajectory is never replaced without --replace.

For a command that learns one (`host learn-trajectory`): `check_storable(info, ...)` refuses,
before anything moves, what the board could not store (no persistent storage, more points than
Info.stored_capacity, another channel count, a learned trajectory stored and no replace);
`store_learned(client, learned, boot=..., replace=...)` then puts it on the board.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from host.cli.board import add_rig_arguments, open_rig
from host.cli.bringup import board_command, boot_trajectory_record, boot_trajectory_text
from host.cli.common import (TRAJECTORY_FLAGS, CommandError, add_trajectory_shape_arguments,
                             non_negative_float, positive_int)
from host.firmware_constants import DEFAULT_DWELL_MS, MAX_REST_MS

ACTIONS = ("show", "clear", "store")
MAX_REST_S = MAX_REST_MS / 1000.0  # the board's rest bound, in seconds
TELEMETRY_MARGIN_S = 30.0        # real seconds a stored playback may be late beyond its rest


# ----------------------------------------------------------------------------- boot-trajectory
def _stored_lines(info):
    capacity = (f" (the board stores up to {info.stored_capacity} points)"
                if info.stored_capacity else "")
    return [f"stored trajectory: {boot_trajectory_text(info)}{capacity}"]


def _record(info):
    return {"persistent_storage": info.persistent_storage, "stored_capacity": info.stored_capacity,
            "boot_trajectory": boot_trajectory_record(info)}


def _report(args, record, lines):
    print(json.dumps(record, indent=2) if args.json else "\n".join(lines))


def _shape_flags_given(args, rotation_default=None, spacing_default=None):
    """The shape flags given on the command line (those at their parser default are not)."""
    defaults = {"start": None, "direction": None, "centre": None, "radius": None,
                "rotation_x": rotation_default, "spacing": spacing_default}
    flags = {**TRAJECTORY_FLAGS, "rotation_x": TRAJECTORY_FLAGS["rotation_x_deg"]}
    return [flags[name] for name, default in defaults.items() if getattr(args, name) != default]


def _store_only_flags(args):
    """The store-only options given (their flags), for show / clear to refuse."""
    given = _shape_flags_given(args)
    given += [flag for name, flag in (("dwell_ms", "--dwell-ms"), ("loops", "--loops"),
                                      ("rest_s", "--rest-s"), ("name", "--name"))
              if getattr(args, name) is not None]
    given += [flag for name, flag in (("boot", "--boot"), ("replace", "--replace")) if getattr(args, name)]
    return given


def _plain_trajectory(args):
    """(Trajectory, dwell_ms, loops, rest_ms, name) of a shape or a targets CSV."""
    from host.cli.play import trajectory_from_args
    # This parser leaves both at None so that show and clear can tell them given.
    args.rotation_x = 0.0 if args.rotation_x is None else args.rotation_x
    args.spacing = 4.0 if args.spacing is None else args.spacing
    trajectory = trajectory_from_args(args, "host boot-trajectory store")
    dwell = args.dwell_ms if args.dwell_ms is not None else DEFAULT_DWELL_MS
    rest_ms = int(round((args.rest_s or 0.0) * 1000))
    return trajectory, dwell, args.loops or 1, rest_ms, args.name or trajectory.name


def _learned_trajectory(args):
    from host.learned_trajectory import LearnedTrajectory
    refused = _shape_flags_given(args)
    refused += [flag for name, flag in (("dwell_ms", "--dwell-ms"), ("loops", "--loops"),
                                        ("rest_s", "--rest-s")) if getattr(args, name) is not None]
    if refused:
        raise CommandError(f"{args.trajectory}: a learned trajectory keeps the dwell and rest it "
                           f"was learned with; {refused[0]} does not apply")
    return LearnedTrajectory.load(args.trajectory)


def check_storable(info, what, *, points=None, channels=None, replace=False, virtual=False):
    """CommandError (one line, naming `what`) when the board of `info` cannot store a trajectory
    of `points` listed points (None: a shape) and `channels` digits per point (None: targets):
    no persistent storage, over Info.stored_capacity, another channel count, or a learned
    trajectory stored already and not `replace`. Checks Info only: nothing moves."""
    from host.rig import rig_pb2
    if not info.persistent_storage:
        raise CommandError(f"{what}: the board reports no persistent storage"
                           + (" (start the virtual Due with --store FILE)" if virtual else ""))
    if points is not None and points > info.stored_capacity:
        raise CommandError(f"{what}: {points} points; the board stores at most "
                           f"{info.stored_capacity} (Info.stored_capacity)")
    if channels is not None and channels != info.channel_count:
        raise CommandError(f"{what}: learned for {channels} channels; the board has "
                           f"{info.channel_count}")
    stored = info.boot_trajectory
    if stored.stored and stored.kind == rig_pb2.TRAJECTORY_KIND_DIGITS and not replace:
        raise CommandError(f"the board stores a learned trajectory ({boot_trajectory_text(info)}); "
                           "give --replace to overwrite it")


def check_play_settings(info, what, *, dwell_ms, loops, rest_ms):
    """CommandError (one line, naming `what`) when the board of `info` would refuse these
    playback settings: a dwell or a rest above Info.max_dwell_ms, more passes than Info.max_loops.
    Checks Info only: nothing moves."""
    for name, value, bound, field in (("dwell", dwell_ms, info.max_dwell_ms, "max_dwell_ms"),
                                      ("rest", rest_ms, info.max_dwell_ms, "max_dwell_ms"),
                                      ("loops", loops, info.max_loops, "max_loops")):
        if value > bound:
            raise CommandError(f"{what}: {name} {value}{'' if name == 'loops' else ' ms'}; the "
                               f"board takes at most {bound} (Info.{field})")


def store_learned(client, learned, *, boot=False, replace=False, name=None):
    """Load a LearnedTrajectory on the board as a digit trajectory and store it with what the
    learning recorded (after check_storable; the board must not be playing). Returns the Info
    the board answered (its boot_trajectory: what is now stored)."""
    client.load_digit_trajectory(learned.targets.tolist(), learned.digits.tolist(),
                                 dwell_ms=learned.dwell_ms, rest_ms=learned.rest_ms)
    return client.store_trajectory(
        boot=boot, replace=replace, name=name or learned.name,
        learned={"model_id": learned.model_id, "passes": learned.passes,
                 "kept_pass": learned.kept_pass, "error_mean_mm": learned.error_mean_mm,
                 "error_max_mm": learned.error_max_mm})


def stop_playback(client, status):
    """Stop a playback the board is running (it vents), saying what it was."""
    from host.rig import rig_pb2
    if status.playback not in (rig_pb2.PLAYBACK_PLAYING, rig_pb2.PLAYBACK_PAUSED):
        return
    client.stop()
    what = "the stored trajectory" if status.from_store else "a loaded trajectory"
    print(f"stopped the playback running on the board ({what}, point {status.point_index} of "
          f"{status.point_count}) and vented")


@board_command
def cmd_boot_trajectory(args):
    if args.action != "store":
        given = ([args.trajectory] if args.trajectory else []) + _store_only_flags(args)
        if given:
            raise CommandError(f"boot-trajectory {args.action}: {given[0]} only goes with store")
    if args.action == "store":
        return _store(args)
    with open_rig(args) as (client, _):
        if args.action == "clear":
            client.clear_boot_trajectory()
        info = client.info()
    lines = ["stored trajectory removed"] if args.action == "clear" else []
    _report(args, _record(info), lines + _stored_lines(info))


def _store(args):
    from host.learned_trajectory import is_learned_trajectory_file
    if args.trajectory is None:
        raise CommandError("boot-trajectory store: give TRAJECTORY (line, circle, lemniscate, a "
                           "targets CSV or a learned-trajectory file)")
    learned = plain = None
    source = Path(args.trajectory)
    if source.is_file() and (source.suffix.lower() == ".json" or is_learned_trajectory_file(source)):
        learned = _learned_trajectory(args)
    else:
        plain = _plain_trajectory(args)
    with open_rig(args) as (client, _):
        info, status = client.info(), client.status()
        if learned is not None:
            check_storable(info, args.trajectory, points=learned.points, channels=learned.channels,
                           replace=args.replace, virtual=args.virtual)
            stop_playback(client, status)
            above = np.any(learned.digits > np.asarray(info.max_digit), axis=1)
            info = store_learned(client, learned, boot=args.boot, replace=args.replace,
                                 name=args.name)
            notes = [f"stored {args.trajectory}: {learned.points} learned points"]
            if above.any():
                notes.append(f"{int(above.sum())} point(s) above the board's limits "
                             f"{list(info.max_digit)}: clamped and flagged when played")
        else:
            trajectory, dwell, loops, rest_ms, name = plain
            listed = trajectory.shape == "waypoints"
            check_storable(info, args.trajectory, points=len(trajectory.targets) if listed else None,
                           replace=args.replace, virtual=args.virtual)
            check_play_settings(info, args.trajectory, dwell_ms=dwell, loops=loops, rest_ms=rest_ms)
            stop_playback(client, status)
            if listed:
                client.load_trajectory("waypoints", waypoints=trajectory.targets, dwell_ms=dwell,
                                       loops=loops, rest_ms=rest_ms)
            else:
                client.load_trajectory(trajectory.shape, dwell_ms=dwell, loops=loops,
                                       rest_ms=rest_ms, **trajectory.parameters)
            info = client.store_trajectory(boot=args.boot, replace=args.replace, name=name)
            notes = [f"stored {trajectory.name}: {len(trajectory.targets)} points"]
    _report(args, _record(info), notes + _stored_lines(info))


def rest_seconds(text):
    import argparse
    value = non_negative_float(text)
    if value > MAX_REST_S:
        raise argparse.ArgumentTypeError(f"{text!r} is above the board's {MAX_REST_S:g} s")
    return value


def register(sub):
    """Add `boot-trajectory` to the `host` subparsers (`play stored` is a TRAJECTORY of play)."""
    p = sub.add_parser(
        "boot-trajectory", help="show, clear or store the trajectory the board keeps in flash",
        description="show: what the board stores (kind, points, dwell, rest, what the learning "
        "recorded: model id, passes, the error at the kept pass; whether it plays at power-up) "
        "and its capacity. clear: remove it. store TRAJECTORY: store a line, circle or "
        "lemniscate (the shape flags), a targets CSV (x,y,z rows: the board inverts them with "
        "its model) or a learned-trajectory file of host learn-trajectory (whole digits the "
        "board plays as they are, with the dwell and rest it was learned with); --boot also "
        "plays it standalone after every reset. A stored learned trajectory is replaced only "
        "with --replace. Every refusal comes before anything moves; a playback the board is "
        "running (the stored one, from power-up) is stopped, vented, before a new one is stored.")
    p.add_argument("action", choices=ACTIONS)
    p.add_argument("trajectory", metavar="TRAJECTORY", nargs="?",
                   help="store: line, circle, lemniscate, a targets CSV or a learned-trajectory file")
    add_trajectory_shape_arguments(p)
    p.set_defaults(rotation_x=None, spacing=None)  # store: 0 deg and 4 mm (see _plain_trajectory)
    p.add_argument("--dwell-ms", type=positive_int, metavar="MS",
                   help=f"store, plain: hold of each point, board ms (default {DEFAULT_DWELL_MS})")
    p.add_argument("--loops", type=positive_int, metavar="N", help="store, plain: passes (default 1)")
    p.add_argument("--rest-s", type=rest_seconds, metavar="S",
                   help="store, plain: vented rest before point 0 of every pass, board seconds "
                        "(default 0)")
    p.add_argument("--name", help="store: the board's label (default: the trajectory's name; "
                   "the board keeps 15 printable ASCII characters)")
    p.add_argument("--boot", action="store_true", help="store: also play it standalone after every reset")
    p.add_argument("--replace", action="store_true",
                   help="store: overwrite a stored learned trajectory")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    add_rig_arguments(p, virtual_time_scale=1.0)
    p.set_defaults(func=cmd_boot_trajectory, robot=None, noise=0.0, dropout=0.0, seed=0)


# ----------------------------------------------------------------------------- play stored
def _file_name(name):
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "stored"


def _refuse_play_options(args):
    if args.mode != "standalone":
        raise CommandError("play stored: the board plays its stored trajectory standalone; "
                           f"--mode {args.mode} does not apply")
    if args.model is not None:
        raise CommandError("play stored: plays what the board stores; --model does not apply")
    if args.dry_run:
        raise CommandError("play stored: --dry-run does not apply (host boot-trajectory show "
                           "says what is stored)")
    given = _shape_flags_given(args, rotation_default=0.0, spacing_default=4.0)
    if given:
        raise CommandError(f"play stored: {given[0]} does not apply (the board stores the trajectory)")
    if args.dwell_ms is not None:
        raise CommandError("play stored: --dwell-ms does not apply (the stored dwell does)")
    if args.detach:
        raise CommandError("play stored: --detach does not apply (host boot-trajectory store "
                           "--boot plays it standalone at power-up)")
    if args.out is None:
        raise CommandError("play stored: --out RUN is required (the run folder)")


@board_command
def cmd_play_stored(args):
    """`host play stored`: the stored trajectory from point 0, measured, into a run folder. It
    ends as `host play` does (host.rig.valve_session): Ctrl-C and SIGTERM stop and vent, SIGHUP
    leaves the standalone playback playing."""
    from host.cli.play import open_play_tracker
    from host.playback import (PlaybackProgress, PointsFile, Trajectory, play_standalone,
                               plot_played, report_markdown, summarize)
    from host.rig import rig_pb2
    from host.rig.valve_session import Stopped, valve_session
    from host.runs import check_run_folder, new_run_folder, versions
    from host.tracking.base import TrackerError

    _refuse_play_options(args)
    check_run_folder(args.out)
    with open_rig(args, heartbeat=True) as (client, rig):
        info, status = client.info(), client.status()
        stored = info.boot_trajectory
        if not stored.stored:
            raise CommandError("play stored: the board stores no trajectory (host boot-trajectory "
                               "store, or host learn-trajectory, stores one)")
        if status.fault != rig_pb2.FAULT_NONE:
            raise CommandError(f"play stored: the board is faulted "
                               f"({rig_pb2.FaultCause.Name(status.fault)}): host clear-fault first")
        if stored.kind == rig_pb2.TRAJECTORY_KIND_TARGETS and not info.model_id:
            raise CommandError("play stored: the stored trajectory is targets and the board runs "
                               "no model (host upload MODEL)")
        run = points_file = tracker = None
        name = stored.name or "stored"
        try:
            tracker = open_play_tracker(args, rig, "play stored")
            with valve_session(client, "host play stored", time_scale=client.time_scale) as valves:
                time_scale = client.time_scale
                run = new_run_folder(args.out)
                stop_playback(client, status)  # vents; play_stored then rests before point 0
                if stored.rest_ms:
                    print(f"the board rests {stored.rest_ms / 1000:g} board s vented before point 0 "
                          f"({stored.rest_ms / 1000 / time_scale:.3g} s real at time scale "
                          f"{time_scale:g})")
                record = {"trajectory": "stored", "stored": boot_trajectory_record(info),
                          "points": stored.point_count, "dwell_ms": stored.dwell_ms,
                          "modes": ["standalone"],
                          "board": {"board_id": info.board_id, "firmware": info.firmware_version,
                                    "protocol": info.protocol_version,
                                    "max_digit": list(info.max_digit),
                                    "link_timeout_ms": valves.configured_ms,
                                    "link_timeout_ms_during_run": valves.lease_ms or valves.configured_ms},
                          "model_id": info.model_id.hex(), "time_scale": time_scale,
                          "tracker": args.tracker or "sim", "seed": args.seed,
                          "robot": rig.robot_name if rig is not None else None,
                          "noise_mm": rig.noise_mm if rig is not None else None,
                          "versions": versions()}
                (run / "run.json").write_text(json.dumps(record, indent=1))
                points_file = PointsFile(run / "points.csv", info.channel_count)
                timeout_s = (stored.rest_ms + stored.dwell_ms) / 1000.0 / time_scale + TELEMETRY_MARGIN_S
                trajectory = Trajectory(name, np.empty((0, 3)))
                with PlaybackProgress(trajectory, "standalone", disable=args.no_progress,
                                      total=stored.point_count) as progress, valves.standalone():
                    points = play_standalone(client, tracker, trajectory, stored.dwell_ms,
                                             time_scale, points_file, timeout_s=timeout_s,
                                             on_point=progress, start=client.play_stored)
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
    summary = summarize(points)
    print(f"{name} stored: {summary['measured']} of {summary['points']} points measured, tip error "
          f"{summary.get('mean_mm', float('nan')):.2f} ± {summary.get('std_mm', float('nan')):.2f} mm "
          f"(max {summary.get('max_mm', float('nan')):.2f})")
    clamped = sum(p.clamped for p in points)
    header = [f"# Stored trajectory playback: {name}", "",
              f"Stored: {boot_trajectory_text(info)}.", "",
              f"Board {info.board_id} (firmware {info.firmware_version}, model "
              f"{info.model_id.hex() or '-'}), played from point 0 after its rest, time scale "
              f"{time_scale:g}" + (f"; {clamped} point(s) clamped to the limits "
                                   f"{list(info.max_digit)}" if clamped else "") + "."]
    (run / "report.md").write_text(report_markdown({(name, "standalone"): summary}, header))
    plot = run / f"{_file_name(name)}.png"
    if points:
        plot_played(name, {"standalone": points}, plot)
    record["results"] = {f"{name} standalone": summary}
    (run / "run.json").write_text(json.dumps(record, indent=1))
    print(f"run folder: {run} (report.md, points.csv, {plot.name}, run.json)")
