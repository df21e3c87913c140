"""`host` commands of static-sample acquisition: acquire (run or resume a plan on a rig),
acquire-export (a run -> the data set CSV `host train` reads), acquire-status (a run's progress)."""
from __future__ import annotations

import datetime as _dt
import json
import shlex
import sys
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path

from host.cli.common import CommandError, fraction_up_to_one, out_path, positive_float, positive_int

# the virtual Due --virtual starts outlives the longest the remaining plan can take by this much
VIRTUAL_SPARE_S = 600.0


# ----------------------------------------------------------------------------- argument types
def capture_start(text):
    """--capture-start: 'now' or an ISO 8601 time (no zone: local time) -> (epoch s, UTC text)."""
    import argparse
    if text == "now":
        moment = _dt.datetime.now(_dt.timezone.utc)
    else:
        try:
            moment = _dt.datetime.fromisoformat(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not 'now' or an ISO 8601 time like "
                                             "2024-05-02T14:03:07.5") from None
        if moment.tzinfo is None:
            moment = moment.astimezone()  # local time, as the operator's clock shows it
    return moment.timestamp(), moment.astimezone(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


# ----------------------------------------------------------------------------- helpers
def _host_version():
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("softarm-host")
    except PackageNotFoundError:
        return "unknown"


def _sampling(args, plan):
    from host.acquisition import SamplingSettings
    from host.acquisition.sampling import (DEFAULT_MIN_READINGS, DEFAULT_MIN_VALID_FRACTION,
                                           DEFAULT_TRACKER_RATE_HZ, DEFAULT_WINDOW_S)
    dwell = args.dwell if args.dwell is not None else plan.dwell_s
    window = args.window if args.window is not None else min(DEFAULT_WINDOW_S, dwell)
    try:
        return SamplingSettings(
            dwell_s=float(dwell), window_s=float(window), settle_mm_s=args.settle,
            settle_timeout_s=args.settle_timeout,
            min_readings=args.min_readings if args.min_readings is not None else DEFAULT_MIN_READINGS,
            min_valid_fraction=(args.min_valid_fraction if args.min_valid_fraction is not None
                                else DEFAULT_MIN_VALID_FRACTION),
            tracker_rate_hz=args.tracker_rate if args.tracker_rate is not None else DEFAULT_TRACKER_RATE_HZ)
    except ValueError as error:
        raise CommandError(f"sampling options: {error}") from None


SAMPLING_FLAGS = ("dwell", "window", "settle", "settle_timeout", "min_readings",
                  "min_valid_fraction", "tracker_rate")


@dataclass
class _Rig:
    client: object           # RigClient
    simulated: object        # the in-process simulated rig's tracker (--virtual), else None
    port: str
    virtual: object          # the in-process SimulatedRig (--virtual), else None
    notes: list              # what the board said before this host did anything


@contextmanager
def _connect(args, remaining_s):
    """The board (and with --virtual the simulated rig started for this command), under the
    valve rule (host.rig.valve_session: every stop vents; the session leases the link timeout
    itself, so that the run records it)."""
    from host.rig.connect import open_board
    from host.rig.link_timeout import check_time_scale
    from host.rig.valve_session import valve_session
    with ExitStack() as stack:
        rig = None
        port = args.port
        if args.virtual:
            from host.cli.board import simulated_rig_from_args
            rig = simulated_rig_from_args(args, args.time_scale,
                                          max_runtime_s=remaining_s * 2 + VIRTUAL_SPARE_S)
            stack.callback(rig.close)
            rig.start()
            port = rig.port
        board = stack.enter_context(open_board(port, time_scale=args.time_scale, timeout=args.timeout))
        stack.enter_context(valve_session(board.client, "host acquire"))
        check_time_scale(board.client, args.time_scale)
        # first of all: did the board vent by itself before (the previous host killed)?
        notes = (["the board had vented by its link timeout before this session (its last "
                  "host went silent)"] if board.client.status().link_lost else [])
        yield _Rig(board.client, rig.tracker if rig is not None else None, board.port, rig, notes)


@contextmanager
def _open_tracker(spec, simulated):
    """(tracker or None for external, its frame): one reading first, so the frame is known and
    a tracker that cannot measure at all stops the command before anything moves. Closed after
    (the simulated rig's own tracker closes with the rig)."""
    from host.tracking.base import TrackerError
    from host.tracking.select import open_tracker
    try:
        tracker = open_tracker(spec, simulated)
    except TrackerError as error:  # one line, however many the tracker's library wrote
        raise CommandError(f"--tracker {spec}: {' '.join(str(error).split())}") from None
    if tracker is None:
        yield None, "external capture (host import-c3d --frame names it)"
        return
    try:
        try:
            tracker.read()
        except TrackerError as error:
            raise CommandError(f"--tracker {spec}: {' '.join(str(error).split())}") from None
        yield tracker, tracker.frame
    finally:
        if tracker is not simulated:
            tracker.close()


def _check_registration(settings, frame, where):
    if settings is None or settings.registration is None:
        return None
    from host.registration import Registration
    registration = Registration.from_dict(settings.registration)
    if frame is not None and registration.from_frame != frame:
        raise CommandError(f"{where}: its registration maps {registration.from_frame!r} -> "
                           f"{registration.to_frame!r}, but the tracker measures in {frame!r} "
                           f"(fit it with host register --from-frame {shlex.quote(frame)})")
    return registration.to_dict()


def _robot_name(args, spec):
    from host.simulated_rig import DEFAULT_ROBOT
    from host.tracking.select import parse_tracker_spec
    if args.robot_name:
        return args.robot_name
    if args.virtual:
        return f"simulated: {args.robot or DEFAULT_ROBOT}"
    if parse_tracker_spec(spec)[0] == "rig":
        return "the standing simulated rig's robot (host virtual-rig --robot)"
    return None


def _simulated_rig_record(args):
    from host.simulated_rig import DEFAULT_ROBOT
    if not args.virtual:
        return None
    return {"robot": args.robot or DEFAULT_ROBOT, "noise_mm": args.noise, "dropout": args.dropout,
            "seed": args.seed}


def _capture(args, external):
    """(epoch s, UTC text) of the external capture's start, asking the operator when not given."""
    if not external:
        if args.capture_start is not None:
            raise CommandError("--capture-start: only with --tracker external")
        return None, None
    if args.capture_start is not None:
        return args.capture_start
    print("Start the capture on the mocap system now, then press Enter (t_s counts from then): ",
          end="", flush=True)
    if not sys.stdin.readline():
        raise CommandError("--tracker external: no capture start (stdin closed); give "
                           "--capture-start now|TIME")
    return capture_start("now")


def _resume_hint(run, args, spec):
    from host.tracking.select import parse_tracker_spec
    parts = ["host", "acquire", "--resume", str(run)]
    if args.port:
        parts += ["--port", args.port]
    elif args.virtual:
        from host.simulated_rig import DEFAULT_NOISE_MM
        parts.append("--virtual")
        for flag, value, default in (("--robot", args.robot, None), ("--noise", args.noise, DEFAULT_NOISE_MM),
                                     ("--dropout", args.dropout, 0.0), ("--seed", args.seed, 0)):
            if value != default:
                parts += [flag, f"{value:g}" if isinstance(value, float) else str(value)]
    if args.time_scale != 1:
        parts += ["--time-scale", f"{args.time_scale:g}"]
    if parse_tracker_spec(spec)[0] in ("rig", "aurora"):
        parts += ["--tracker", spec]
    return " ".join(shlex.quote(p) for p in parts)


def _check_board(plan, info, status):
    from host.acquisition import BoardRefused, check_board_ready
    try:
        check_board_ready(plan, info, status)
    except BoardRefused as error:
        raise CommandError(str(error)) from None


# ----------------------------------------------------------------------------- acquire
def cmd_acquire(args):
    from host.rig.errors import RigException
    from host.rig.virtual_due import VirtualDueError
    from host.simulated_rig import RobotError

    if args.resume is None and args.plan is None:
        raise CommandError("host acquire: give PLAN (and --out RUN) for a new run, or --resume RUN")
    if args.resume is None and args.out is None:
        raise CommandError("host acquire: --out RUN is required for a new run (the run file)")
    if args.resume is not None and args.out is not None:
        raise CommandError("host acquire: --out and --resume exclude each other (a resumed run "
                           "stays in its file)")
    if not args.virtual and args.robot is not None:
        raise CommandError("--robot is the simulated rig's robot: use it with --virtual")
    from host.rig.connect import time_scale_of
    from host.rig.valve_session import Stopped
    if args.resume is None or args.time_scale is not None:
        args.time_scale = time_scale_of(args)  # a resume without it takes the run's (_resume)
    try:
        if args.resume is not None:
            _resume(args)
        else:
            _start(args)
    except (RigException, VirtualDueError, RobotError) as error:
        raise CommandError("; ".join(str(error).splitlines())) from error
    except Stopped as stop:
        if stop.outcome is None:
            stop.outcome = ("outside a session, while no sample was being taken (host "
                            "acquire-status RUN shows what is stored)")
        raise


def _start(args):
    from host.acquisition import RunStore, board_identity, plan_sha256, tracker_identity
    from host.plans import check_against_rig, load_plan
    from host.rig_settings import load_settings
    from host.tracking.select import parse_tracker_spec

    plan = load_plan(args.plan)
    out = out_path(args.out, inputs=[args.plan])
    if out.exists():
        raise CommandError(f"{out}: exists; continue that run with --resume {out}, or give a new --out")
    settings = load_settings(args.settings) if args.settings else None
    if settings is not None:
        check_against_rig(plan, settings)
    spec = args.tracker or ("sim" if args.virtual else None)
    if spec is None:
        raise CommandError("--tracker: say what measures the tip (sim with --virtual, rig:SOCKET, "
                           "aurora[:...], external)")
    external = parse_tracker_spec(spec)[0] == "external"
    if external and args.settle is not None:
        raise CommandError("--settle: settling is detected from the tracker stream; an external "
                           "tracker has none here (use the fixed dwell)")
    sampling = _sampling(args, plan)
    capture = _capture(args, external)
    with _connect(args, len(plan) * sampling.timeout_s / args.time_scale) as rig, \
            _open_tracker(spec, rig.simulated) as (tracker, frame):
        client = rig.client
        registration = _check_registration(settings, None if external else frame, args.settings)
        info = client.info()
        _check_board(plan, info, client.status())
        meta = {
            "run_name": out.name, "host_version": _host_version(),
            "plan": {"path": str(Path(args.plan).resolve()), "sha256": plan_sha256(args.plan),
                     "kind": plan.kind, "parameters": plan.parameters, "seed": plan.seed,
                     "steps": len(plan), "channels": plan.n_channels, "limits": list(plan.limits),
                     "dwell_s": plan.dwell_s, "actuator": plan.actuator,
                     "text": Path(args.plan).read_text(encoding="utf-8")},
            "robot": _robot_name(args, spec) or f"{plan.actuator} module",
            "board": board_identity(info), "board_link_timeout_ms": int(info.link_timeout_ms),
            "time_scale": args.time_scale,
            "tracker": {"spec": spec, **tracker_identity(spec, frame)},
            "registration": registration,
            "frame": registration["to_frame"] if registration else frame,
            "settings": settings.to_dict() if settings else None,
            "settings_path": str(Path(args.settings).resolve()) if args.settings else None,
            "sampling": sampling.to_dict(), "sampling_text": sampling.describe(),
            "simulated_rig": _simulated_rig_record(args),
        }
        store = RunStore.create(out, meta)
        try:
            store.lock()
            details = {"port": rig.port, "tracker_spec": spec, "virtual": bool(args.virtual),
                       "plant": "a fresh simulated rig, the robot at rest" if rig.virtual else None}
            _run_session(args, store, plan, rig, tracker, sampling, details, capture, spec)
        finally:
            store.close()


def _resume(args):
    from host.acquisition import (RunStore, board_identity, differences, plan_sha256,
                                  tracker_identity, write_command_log)
    from host.acquisition.sampling import SamplingSettings
    from host.plans import load_plan
    from host.rig_settings import load_settings
    from host.tracking.select import parse_tracker_spec

    given = [f"--{name.replace('_', '-')}" for name in SAMPLING_FLAGS if getattr(args, name) is not None]
    if given:
        raise CommandError(f"{', '.join(given)}: a resumed run keeps the sampling it started with")
    store = RunStore.open(args.resume)
    try:
        store.lock()
        meta = store.meta
        if args.time_scale is None:  # the board's clock as the run recorded it
            args.time_scale = float(meta["time_scale"])
            if args.time_scale != 1:
                print(f"time scale {args.time_scale:g}, as the run recorded it (--time-scale "
                      "says otherwise)")
        plan_path = Path(args.plan or meta["plan"]["path"])
        if not plan_path.is_file():
            raise CommandError(f"{plan_path}: the run's plan file is gone; give it as PLAN")
        if plan_sha256(plan_path) != meta["plan"]["sha256"]:
            raise CommandError(f"{plan_path}: not the plan {args.resume} started with (SHA-256 "
                               f"{plan_sha256(plan_path)[:12]}..., the run's is "
                               f"{meta['plan']['sha256'][:12]}...)")
        plan = load_plan(plan_path)
        sampling = SamplingSettings.from_dict(meta["sampling"])
        if args.settings:
            settings = load_settings(args.settings)
            if settings.registration != meta["registration"]:
                raise CommandError(f"{args.settings}: its registration differs from the one the run "
                                   "started with (a run keeps one frame)")
        sessions = store.sessions()
        last = sessions[-1] if sessions else None
        if last is not None and last["ended_utc"] is None:
            store.end_session(last["session"], "did not stop cleanly (killed, crash or power cut); "
                              "the board vented by its link timeout")
            store.event(last["session"], "unclean-end", "found at resume: no end recorded")
        for session in sessions:  # the store is the record: the logs hold exactly its samples
            log = session["details"].get("command_log")
            if log:
                write_command_log(log, [s for s in store.samples() if s.session == session["session"]],
                                  plan.n_channels, session["details"]["capture_start_utc"])
        done = store.count()
        if done == len(plan):
            print(f"{args.resume}: all {len(plan)} steps are stored; nothing to resume "
                  f"(export: host acquire-export {args.resume} --out DATA.csv)")
            return
        spec = args.tracker or meta["tracker"]["spec"]
        external = parse_tracker_spec(spec)[0] == "external"
        capture = _capture(args, external)
        remaining_s = (len(plan) - done) * sampling.timeout_s / args.time_scale
        with _connect(args, remaining_s) as rig, \
                _open_tracker(spec, rig.simulated) as (tracker, frame):
            info = rig.client.info()
            _check_board(plan, info, rig.client.status())
            found = {"board": board_identity(info),
                     "tracker": {"spec": spec, **tracker_identity(spec, frame)},
                     "simulated_rig": _simulated_rig_record(args)}
            recorded = {"board": meta["board"], "tracker": meta["tracker"],
                        "simulated_rig": meta["simulated_rig"]}
            recorded["tracker"] = {k: v for k, v in recorded["tracker"].items() if k != "spec"}
            found["tracker"] = {k: v for k, v in found["tracker"].items() if k != "spec"}
            changed = [f"{what}: {text}" for what in ("board", "tracker")
                       for text in differences(recorded[what], found[what])]
            if recorded["simulated_rig"] and found["simulated_rig"]:
                changed += [f"simulated rig: {text}" for text in
                            differences(recorded["simulated_rig"], found["simulated_rig"])]
            if changed and not args.accept_differences:
                raise CommandError(f"{args.resume}: the rig differs from the one the run recorded: "
                                   f"{'; '.join(changed)} (--accept-differences continues anyway "
                                   "and records it)")
            if rig.virtual is not None:
                plant = ("a fresh simulated rig: the simulated robot restarts from rest, without "
                         "the history of the steps before (a real module keeps some: hysteresis, creep)")
            else:
                plant = ("the valves were vented between the sessions: the module restarts from "
                         "(near) rest, not from the last step's shape")
            print(f"resuming {args.resume} at {done} of {len(plan)} samples; {plant}")
            details = {"port": rig.port, "tracker_spec": spec, "virtual": bool(args.virtual),
                       "plant": plant, "accepted_differences": changed}
            _run_session(args, store, plan, rig, tracker, sampling, details, capture, spec)
    finally:
        store.close()


def _run_session(args, store, plan, rig, tracker, sampling, details, capture, spec):
    from host.acquisition import Session
    from host.plans import format_duration

    epoch, utc = capture
    done = store.count()
    left = len(plan) - done
    rig_s = left * (sampling.timeout_s if sampling.settling else sampling.dwell_s)
    print(f"run {store.path}: plan {store.meta['plan']['path']} ({plan.kind}, {len(plan)} steps), "
          f"{done} stored, {left} to take")
    print(f"tracker {spec} (frame {store.meta['tracker']['frame']}); positions exported in frame "
          f"{store.meta['frame']}")
    print(f"sampling: {sampling.describe()}")
    bound = "at most " if sampling.settling else ""
    print(f"rig time {bound}{format_duration(rig_s)}"
          + (f" = {format_duration(rig_s / args.time_scale)} real at time scale {args.time_scale:g}"
             if args.time_scale != 1 else ""), flush=True)
    session = Session(store, plan, rig.client, tracker, sampling, details=details,
                      time_scale=args.time_scale, capture_start_epoch=epoch, capture_start_utc=utc,
                      progress=not args.no_progress, stop_after=args.stop_after, notes=rig.notes)
    result = session.run()
    for note in result.notes:
        print(f"note: {note}")
    print(f"session {result.session}: {result.taken} samples ({result.flagged} flagged"
          + (f", {result.retaken} taken again after a link loss" if result.retaken else "")
          + f"); run {result.done} of {result.total}; {result.end_reason}; {result.vent}")
    timings = store.sessions()[-1]["details"].get("durable_write_ms")
    if timings:
        print(f"durable writes (SQLite WAL, synchronous=FULL: one fsync per sample): mean "
              f"{timings['mean']:.2f} ms, p95 {timings['p95']:.2f} ms per sample")
    if tracker is None and result.taken:
        print(f"command log: {session.details['command_log']} (host import-c3d CAPTURE.c3d "
              f"--log {session.details['command_log']} --out DATA.csv)")
    if result.complete:
        print(f"run complete: host acquire-export {store.path} --out DATA.csv")
        return
    hint = _resume_hint(store.path, args, spec)
    if result.interrupted_by:
        stop = result.interrupted_by
        stop.outcome = f"stored {result.done} of {result.total}; {result.vent}; resume with: {hint}"
        raise stop
    if result.error:
        raise CommandError(f"{result.error}; stored {result.done} of {result.total} in "
                           f"{store.path}; {result.vent}; resume with: {hint}")
    print(f"resume with: {hint}")


# ----------------------------------------------------------------------------- export, status
def cmd_acquire_export(args):
    from host.acquisition import RunStore, export_run, write_flagged
    from host.data import save_dataset

    out = out_path(args.out, inputs=[args.run])
    with RunStore.open(args.run) as store:
        export = export_run(store, keep_flagged=args.keep_flagged, tracker_frame=args.tracker_frame)
        save_dataset(export.dataset, out)
        flagged_path = out.with_name(f"{out.stem}.flagged.csv")
        write_flagged(export, flagged_path, store.meta["plan"]["channels"])
        total = store.meta["plan"]["steps"]
    n = len(export.dataset)
    print(f"wrote {n} samples to {out} (frame {export.frame}); {len(export.flagged)} flagged "
          + ("kept (column flagged)" if args.keep_flagged else "left out")
          + (f", {len(export.without_position)} without a valid reading left out"
             if export.without_position and args.keep_flagged else "")
          + f", listed in {flagged_path}")
    for s in export.flagged[:20]:
        print(f"  step {s.step} ({' '.join(map(str, s.applied))}): {'; '.join(s.reasons)}")
    if len(export.flagged) > 20:
        print(f"  ... {len(export.flagged) - 20} more in {flagged_path}")
    if n == 0:
        print("warning: no sample is left in the data set (all flagged or none taken); "
              "--keep-flagged keeps the flagged ones that have a position")
    if export.missing:
        print(f"warning: the run is unfinished: {len(export.missing)} of {total} steps not taken "
              f"(host acquire --resume {args.run})")


def cmd_acquire_status(args):
    from host.acquisition import RunStore

    with RunStore.open(args.run) as store:
        meta, sessions = store.meta, store.sessions()
        samples = store.samples()
    flagged = sum(s.flagged for s in samples)
    total = meta["plan"]["steps"]
    record = {"run": str(args.run), "plan": {k: v for k, v in meta["plan"].items() if k != "text"},
              "robot": meta["robot"], "board": meta["board"], "tracker": meta["tracker"],
              "frame": meta["frame"], "time_scale": meta["time_scale"],
              "sampling": meta["sampling"], "samples": len(samples), "steps": total,
              "flagged": flagged, "complete": len(samples) == total, "sessions": sessions}
    if args.json:
        print(json.dumps(record, indent=2))
        return
    board = meta["board"]
    print(f"run       {args.run}, created {meta['created_utc']}")
    print(f"plan      {meta['plan']['path']} ({meta['plan']['kind']}, {total} steps, seed "
          f"{meta['plan']['seed']}, sha256 {meta['plan']['sha256'][:12]}...)")
    print(f"robot     {meta['robot']}")
    print(f"board     {board['board_id']}, firmware {board['firmware_version']}, protocol "
          f"{board['protocol_version']}, limits {' '.join(map(str, board['max_digit']))}; "
          f"time scale {meta['time_scale']:g}")
    print(f"tracker   {meta['tracker']['spec']} (frame {meta['tracker']['frame']}); exported in "
          f"frame {meta['frame']}")
    print(f"sampling  {meta['sampling_text']}")
    print(f"samples   {len(samples)} of {total} ({flagged} flagged)"
          + ("" if len(samples) < total else ", complete"))
    for s in sessions:
        end = s["end_reason"] or "running, or killed without a trace yet (no end recorded)"
        scale = s["details"].get("time_scale", meta["time_scale"])
        print(f"session {s['session']}  {s['started_utc']}  time scale {scale:g}  "
              f"{s['samples']} samples  {end}")


# ----------------------------------------------------------------------------- parser
def register(sub):
    """Add acquire, acquire-export and acquire-status to the `host` subparsers."""
    from host.cli.board import add_simulated_rig_arguments
    from host.rig.connect import add_board_arguments
    from host.simulated_rig import DEFAULT_TIME_SCALE
    from host.tracking.select import TRACKER_HELP, tracker_spec

    p = sub.add_parser(
        "acquire", help="take a plan's static samples on a rig, durably; resume after any stop",
        description="Execute a sampling plan (host plan ...) on a board: for every step set the "
        "digits, wait for steady state (the fixed dwell, or --settle: until the tip's drift over "
        "the last --window is below a threshold, flagged at --settle-timeout) and store the mean "
        "of the tracker's valid readings over the settled end of the dwell with their count, "
        "spread, quality and drift. Too few valid readings flag a sample. Every sample is "
        "committed to the run file (SQLite, WAL, one fsync per sample) with the run's metadata "
        "(robot, limits, plan and its hash, seeds, board and firmware, tracker, frame). Any stop "
        "vents the valves: Ctrl-C, SIGTERM, SIGHUP, host estop or host vent from another terminal, "
        "--stop-after and a clean end from the host; a killed host by the board's link timeout "
        "(at --time-scale K leased, if needed, to last 0.25 s real, and recorded; the board "
        "ends the lease at the link loss). host acquire --resume RUN continues where the run stopped "
        "(crash, kill -9, USB unplug, power cut): no sample lost, none taken twice; it checks "
        "that the plan file, the board and the tracker are the ones recorded. With --tracker "
        "external the run writes the command log step,u0..,t_s (t_s from the capture start) "
        "beside RUN for host import-c3d. Exit codes: 0 done (or --stop-after), 2 an error (bad "
        "input, link lost, board fault, tracker failure, host estop or host vent from another "
        "terminal: the message says how to resume), 130 Ctrl-C, 143 SIGTERM, 129 SIGHUP (the "
        "terminal went away); every one of them vents from the host.")
    p.add_argument("plan", nargs="?", metavar="PLAN",
                   help="the plan file (host plan ...); with --resume: default the run's, checked by hash")
    p.add_argument("--out", metavar="RUN", help="the run file to create (SQLite), for a new run")
    p.add_argument("--resume", metavar="RUN", help="continue this run where it stopped")
    p.add_argument("--accept-differences", action="store_true",
                   help="with --resume: continue on a board or tracker that differs from the "
                        "recorded one (the differences are recorded)")
    p.add_argument("--tracker", type=tracker_spec, metavar="SPEC",
                   help=TRACKER_HELP + " (default: sim with --virtual; with --resume the run's)")
    p.add_argument("--settings", metavar="PATH",
                   help="rig settings: the plan is checked against its limits and channels; its "
                        "registration (host register) moves exported positions to the robot base")
    p.add_argument("--robot-name", metavar="TEXT",
                   help="what the run's metadata calls the robot (default: the simulated robot "
                        "with --virtual, else the plan's module)")
    sampling = p.add_argument_group("sampling (a resumed run keeps the ones it started with)")
    sampling.add_argument("--dwell", type=positive_float, metavar="S",
                          help="fixed dwell per sample, rig seconds (default: the plan's; 5 s "
                               "silicone, 2 s McKibben)")
    sampling.add_argument("--window", type=positive_float, metavar="S",
                          help="the settled end averaged: the last S seconds (default 1)")
    sampling.add_argument("--settle", type=positive_float, metavar="MM_PER_S",
                          help="settling detection: end a sample as soon as the drift (least-"
                               "squares slope of the valid readings over the last --window) is "
                               "below this, e.g. 2")
    sampling.add_argument("--settle-timeout", type=positive_float, metavar="S",
                          help="with --settle: flag a sample not settled after S rig seconds "
                               "(default 3 dwells)")
    sampling.add_argument("--min-readings", type=positive_int, metavar="N",
                          help="flag a sample with fewer valid readings in the window (default 5)")
    sampling.add_argument("--min-valid-fraction", type=fraction_up_to_one, metavar="F",
                          help="... or with valid readings below this share of the window's "
                               "(default 0.5)")
    sampling.add_argument("--tracker-rate", type=positive_float, metavar="HZ",
                          help="tracker reads per rig second (default 50; repeated frames are "
                               "not counted)")
    p.add_argument("--capture-start", type=capture_start, metavar="now|TIME",
                   help="--tracker external: when the mocap capture started (ISO 8601, local "
                        "time without a zone); default: ask the operator to start it and press Enter")
    p.add_argument("--stop-after", type=positive_int, metavar="N",
                   help="take N samples in this session, then vent and stop (resume later)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_board_arguments(p, virtual_time_scale=DEFAULT_TIME_SCALE)
    add_simulated_rig_arguments(p)
    p.set_defaults(func=cmd_acquire)

    p = sub.add_parser(
        "acquire-export", help="an acquisition run -> the data set CSV host train reads",
        description="Write a run's samples as a data set: step, u0.., x,y,z (mm), the plan's tags "
        "(pattern, level, visit) and session, readings, valid_readings, spread_mm, quality, "
        "speed_mm_s, duration_s as extra columns; the run's metadata as # comment lines, "
        "# units: digits and # frame: (the robot base when the run has a registration, else "
        "the tracker frame). Flagged samples are left out and listed (on stdout and in "
        "OUT.flagged.csv); --keep-flagged keeps those that have a position, with a flagged column.")
    p.add_argument("run", metavar="RUN")
    p.add_argument("--out", required=True, metavar="DATA.csv")
    p.add_argument("--keep-flagged", action="store_true",
                   help="keep flagged samples that have a position (column flagged)")
    p.add_argument("--tracker-frame", action="store_true",
                   help="positions in the tracker frame even when the run has a registration")
    p.set_defaults(func=cmd_acquire_export)

    p = sub.add_parser("acquire-status", help="an acquisition run's metadata, progress and sessions",
                       description="Print what a run file holds: plan, robot, board, tracker, frame, "
                       "sampling, samples stored and flagged, and every session with how it ended.")
    p.add_argument("run", metavar="RUN")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=cmd_acquire_status)
