"""`host` commands for preparing and characterizing a rig: plan, calibrate, register, characterize."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from host.cli.common import (CommandError, int_in_range, noise_mm, out_path, positive_float,
                             positive_int)
# the TLC5628's outputs: a plan for more could never run on the board
from host.firmware_constants import MAX_CHANNELS, MCKIBBEN_MAX_DIGIT, SILICONE_MAX_DIGIT


def _non_negative_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be an integer >= 0")
    return value


def _digit(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer digit") from None
    if not 0 <= value <= 255:
        raise argparse.ArgumentTypeError(f"{text!r} must be a digit 0..255")
    return value


def _limit(text):
    value = _digit(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: a limit must be at least 1")
    return value


def _settings(args):
    from host.rig_settings import settings_or_default
    return settings_or_default(getattr(args, "settings", None), getattr(args, "actuator", None))


def _rig(args):
    """(channels, limits, dwell, settings) from --channels/--limits/--dwell over the settings."""
    settings = _settings(args)
    if args.limits:
        # The channel count comes from --channels or the settings, never from how many limits
        # were typed: --limits 10 20 on a 3-channel rig is a mistake, not a 2-channel plan.
        channels = args.channels or settings.channels
        limits = args.limits * channels if len(args.limits) == 1 else args.limits
        if len(limits) != channels:
            source = "--channels" if args.channels else (args.settings or "the default rig settings")
            raise CommandError(f"--limits {' '.join(map(str, args.limits))}: {len(limits)} values "
                               f"for {channels} channels ({source}); give one, or one per channel "
                               "(--channels N for another count)")
    else:
        channels = args.channels or settings.channels
        limits = list(settings.limits) if channels == settings.channels else [settings.limits[0]] * channels
    if args.settings:
        if channels != settings.channels:
            raise CommandError(f"--channels {channels}: the rig ({args.settings}) has {settings.channels}")
        over = [(i, v) for i, v in enumerate(limits) if v > settings.limits[i]]
        if over:
            i, v = over[0]
            raise CommandError(f"--limits: channel {i} limit {v} is above the rig's {settings.limits[i]} "
                               f"({args.settings})")
    return channels, limits, args.dwell or settings.dwell_s, settings


def _write_plan(plan, args, settings):
    from host.plans import review, save_plan
    out = out_path(args.out)
    save_plan(plan, out)
    print(review(plan, settings.pressure))
    print(f"wrote plan ({len(plan)} steps) to {out}")


def cmd_plan_grid(args):
    from host.plans import grid_plan
    channels, limits, dwell, settings = _rig(args)
    levels = args.levels[0] if len(args.levels) == 1 else args.levels
    if not isinstance(levels, int) and len(levels) != channels:
        raise CommandError(f"--levels: {len(levels)} counts for {channels} channels (give one, or one per channel)")
    plan = grid_plan(limits, levels, order=args.order, seed=args.seed, dwell_s=dwell, actuator=settings.actuator)
    _write_plan(plan, args, settings)


def cmd_plan_random(args):
    from host.plans import random_plan
    _, limits, dwell, settings = _rig(args)
    plan = random_plan(limits, args.samples, seed=args.seed, dwell_s=dwell, actuator=settings.actuator)
    _write_plan(plan, args, settings)


def cmd_plan_repeatability(args):
    from host.plans import repeatability_plan
    channels, limits, dwell, settings = _rig(args)
    chosen = None
    if args.point:
        for point in args.point:
            if len(point) != channels:
                raise CommandError(f"--point {' '.join(map(str, point))}: {len(point)} digits for {channels} channels")
        chosen = np.array(args.point)
    plan = repeatability_plan(limits, args.points, args.visits, seed=args.seed, random_levels=args.random_levels,
                              chosen=chosen, dwell_s=dwell, actuator=settings.actuator)
    _write_plan(plan, args, settings)


def cmd_plan_characterization(args):
    from host.plans import characterization_plan
    _, limits, dwell, settings = _rig(args)
    if args.workspace_levels == 1:
        raise CommandError("--workspace-levels: 0 (no workspace grid) or at least 2")
    plan = characterization_plan(limits, args.levels, args.workspace_levels, args.repeat_points, args.visits,
                                 seed=args.seed, dwell_s=dwell, actuator=settings.actuator)
    _write_plan(plan, args, settings)


def cmd_plan_review(args):
    from host.plans import check_against_rig, load_plan, review
    plan = load_plan(args.plan)
    settings = _settings(args)
    if args.settings:
        check_against_rig(plan, settings)
    print(review(plan, settings.pressure))


def cmd_plan_simulate(args):
    from host.data import save_dataset
    from host.plans import load_plan
    from host.sim import PneumaticModule
    from host.sim.acquisition import simulate_run
    from host.sim.memory import calibrated_memory_module

    out = out_path(args.out)
    plan = load_plan(args.plan)
    top = max(plan.limits)
    robot = calibrated_memory_module(max_digit=top) if args.memory else PneumaticModule(max_digit=top)
    dataset = simulate_run(plan, robot, noise_sigma_mm=args.noise, seed=args.seed, settled_s=args.settled,
                           progress=not args.no_progress)
    save_dataset(dataset, out)
    kind = "with the calibrated hysteresis and creep" if args.memory else "memoryless"
    print(f"wrote {len(dataset)} samples of {args.plan} on the simulated module ({kind}, noise "
          f"{args.noise:g} mm) to {out}")


def _settings_to_update(args, command):
    """(settings, file to write) for calibrate / register: --settings is updated (started from the
    defaults for --actuator when it does not exist yet), or --out written."""
    from host.rig_settings import default_settings

    target = args.out or args.settings
    if target is None:
        raise CommandError(f"host {command}: give --settings PATH (the file to update) or --out PATH")
    if args.settings and not Path(args.settings).exists():
        return default_settings(args.actuator or "silicone"), out_path(target)
    return _settings(args), out_path(target)


def cmd_calibrate(args):
    from host.calibration import PA_PER_BAR, fit_pressure_line, read_pressure_pairs
    from host.rig_settings import save_settings

    settings, out = _settings_to_update(args, "calibrate")
    digits, bar = read_pressure_pairs(args.pairs)
    fit = fit_pressure_line(digits, bar, source=f"fitted from {Path(args.pairs).name}")
    print(f"{len(digits)} pairs, {np.unique(digits).size} distinct digits from {args.pairs}")
    print("  digit   measured bar   fitted bar   residual bar   residual Pa")
    fitted = fit.line.to_bar(digits)
    for d, measured, f, r in zip(digits, bar, fitted, fit.residuals_bar):
        print(f"  {d:5g}   {measured:12.5f}   {f:10.5f}   {r:+12.5f}   {r * PA_PER_BAR:+11.1f}")
    print(f"fit: {fit.line.describe()}")
    print(f"residual RMS {fit.rms_bar:.5f} bar = {fit.rms_bar * PA_PER_BAR:.1f} Pa, R^2 = {fit.r_squared:.6f}")
    old = settings.pressure
    for limit in sorted(set(settings.limits)):
        print(f"at digit {limit}: {float(fit.line.to_bar(limit)):.4f} bar = {float(fit.line.to_pa(limit)):.0f} Pa "
              f"(was {float(old.to_bar(limit)):.4f} bar = {float(old.to_pa(limit)):.0f} Pa, {old.source})")
    save_settings(settings.with_changes(pressure=fit.line), out)
    print(f"wrote the pressure line into {out}")


def cmd_register(args):
    from host.registration import fit_registration, read_reference_points
    from host.rig_settings import save_settings

    settings, out = _settings_to_update(args, "register")
    tracker, base, names = read_reference_points(args.points)
    fit = fit_registration(tracker, base, args.from_frame, args.to_frame)
    reg = fit.registration
    print(f"{len(names)} reference points from {args.points}; {args.from_frame} -> {args.to_frame}")
    width = max(len(n) for n in names)
    for name, residual in zip(names, fit.residuals_mm):
        print(f"  {name:<{width}s}  residual {residual:8.3f} mm")
    angle = np.degrees(np.arccos(np.clip((np.trace(reg.rotation) - 1.0) / 2.0, -1.0, 1.0)))
    print(f"RMS {reg.rms_mm:.3f} mm, largest {fit.residuals_mm.max():.3f} mm")
    print(f"rotation ({angle:.2f} degrees):")
    for row in reg.rotation:
        print("  " + "  ".join(f"{v:+.6f}" for v in row))
    print(f"translation: {' '.join(f'{v:+.3f}' for v in reg.translation_mm)} mm")
    save_settings(settings.with_changes(registration=reg.to_dict()), out)
    print(f"wrote the registration into {out}")


def cmd_characterize(args):
    from host.characterize import characterize, load_run

    settings = _settings(args)
    dataset = load_run(args.run)
    run = Path(args.run)
    out = Path(args.out) if args.out else (run / "characterization" if run.is_dir()
                                           else run.with_name(run.stem + "_characterization"))
    if not out.parent.exists():
        raise CommandError(f"{out}: output folder {out.parent} does not exist")
    result = characterize(dataset, out, settings.pressure, settings.actuator)
    for key, path in result["files"].items():
        print(f"{key}: {path}")


# ----------------------------------------------------------------------------- parser
def _rig_options(p, with_out=True):
    p.add_argument("--settings", metavar="PATH", help="rig settings file (limits, channels, dwell, pressure "
                   "line); default: the built-in ones for --actuator")
    p.add_argument("--actuator", choices=["silicone", "mckibben"],
                   help=f"module type for the defaults: limit {SILICONE_MAX_DIGIT} / "
                   f"{MCKIBBEN_MAX_DIGIT} digits, dwell 5 / 2 s (default silicone)")
    p.add_argument("--channels", type=int_in_range(1, MAX_CHANNELS), metavar="N",
                   help=f"valve channels, 1..{MAX_CHANNELS} (the board's DAC outputs; default: "
                        "the settings', 3)")
    p.add_argument("--limits", type=_limit, nargs="+", metavar="D",
                   help="highest digit, one for every channel or one per channel (default: the settings')")
    p.add_argument("--dwell", type=positive_float, metavar="S",
                   help="seconds per sample (default: the settings', 5 s silicone, 2 s McKibben)")
    p.add_argument("--seed", type=int, default=0)
    if with_out:
        p.add_argument("--out", required=True, metavar="PLAN", help="plan file to write (CSV)")


def register(sub):
    """Add plan, calibrate, register and characterize to the `host` subparsers."""
    from host.cli.common import Parser

    plan = sub.add_parser("plan", help="sampling plans: build, review, simulate",
                          description="Build a sampling plan file (every step's digits and tags, with "
                          "parameters, seed, limits and dwell), review one (samples, rig time, steps per "
                          "pattern) or run one on the simulated module.")
    plans = plan.add_subparsers(dest="plan_command", required=True, parser_class=Parser)

    p = plans.add_parser("grid", help="permutation grid, 0..limit per channel",
                         description="Every combination of equally spaced digits from 0 to each channel's "
                         "limit (thesis: 20 levels -> 8000 samples), in product order (last channel fastest) "
                         "or shuffled.")
    p.add_argument("--levels", type=positive_int, nargs="+", default=[20], metavar="L",
                   help="levels, one for every channel or one per channel (default 20)")
    p.add_argument("--order", choices=["product", "shuffled"], default="product")
    _rig_options(p)
    p.set_defaults(func=cmd_plan_grid)

    p = plans.add_parser("random", help="uniformly random digits",
                         description="Uniformly random integer digits, 0..limit per channel.")
    p.add_argument("--samples", type=positive_int, default=8000)
    _rig_options(p)
    p.set_defaults(func=cmd_plan_random)

    p = plans.add_parser("repeatability", help="the repeatability protocol of eq. 4.2",
                         description="For each point A: rest -> A -> random -> A -> ... (thesis: 20 visits "
                         "to each of 9 points: elongation, one-chamber and two-chamber inputs in turn, the "
                         "random inputs from the workspace grid).")
    p.add_argument("--points", type=positive_int, default=9, help="points A drawn (default 9)")
    p.add_argument("--visits", type=positive_int, default=20, help="visits to each point (default 20)")
    p.add_argument("--random-levels", type=positive_int, default=20,
                   help="grid the points and the random inputs come from (default 20 levels)")
    p.add_argument("--point", type=_digit, nargs="+", action="append", metavar="D",
                   help="a point A in digits, one per channel (repeat the option; replaces --points)")
    _rig_options(p)
    p.set_defaults(func=cmd_plan_repeatability)

    p = plans.add_parser("characterization", help="section 4.2.2: patterns, workspace, repeatability",
                         description="The kinematic characterization in the thesis' order: all chambers "
                         "together (elongation), each chamber, each pair of adjacent chambers (--levels "
                         "each, 0 to the limit), the workspace grid and the repeatability protocol.")
    p.add_argument("--levels", type=positive_int, default=11, help="levels per pattern (default 11)")
    p.add_argument("--workspace-levels", type=_non_negative_int, default=20,
                   help="workspace grid levels per channel (default 20; 0 leaves it out)")
    p.add_argument("--repeat-points", type=_non_negative_int, default=9,
                   help="repeatability points (default 9; 0 leaves the protocol out)")
    p.add_argument("--visits", type=positive_int, default=20, help="visits to each point (default 20)")
    _rig_options(p)
    p.set_defaults(func=cmd_plan_characterization)

    p = plans.add_parser("review", help="samples, rig time and steps per pattern of a plan file",
                         description="Print what a plan will do before it runs: samples x dwell = rig time, "
                         "steps per pattern, limits in digits, bar and Pa. With --settings, refuse a plan "
                         "the rig cannot run (channels, limits).")
    p.add_argument("plan", metavar="PLAN")
    p.add_argument("--settings", metavar="PATH", help="rig settings to check the plan against")
    p.set_defaults(func=cmd_plan_review)

    p = plans.add_parser("simulate", help="run a plan on the simulated module (no board)",
                         description="Hold every step for the plan's dwell on the simulated module, read the "
                         "mean of the settled end of each dwell with tracker noise and write the data set "
                         "with the plan's tags as columns (what `host characterize` reads).")
    p.add_argument("plan", metavar="PLAN")
    p.add_argument("--memory", action="store_true",
                   help="the module with the calibrated hysteresis and creep (default: memoryless)")
    p.add_argument("--noise", type=noise_mm, default=0.7, metavar="MM",
                   help="tracker noise sigma per axis and sample, mm (default 0.7, the Aurora's RMS)")
    p.add_argument("--settled", type=positive_float, default=1.0, metavar="S",
                   help="the steady reading averages the last S seconds of each dwell (default 1)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--out", required=True, metavar="DATA.csv")
    p.set_defaults(func=cmd_plan_simulate)

    p = sub.add_parser("calibrate", help="fit the digit -> pressure line into the rig settings",
                       description="Fit p = a d + b (bar) to measured pairs (a CSV with columns digit,bar: "
                       "the valve digit and the gauge reading) and store it in the rig settings. Prints "
                       "every residual, the RMS and R^2 (bar and Pa). Default line: thesis eq. 4.1.")
    p.add_argument("pairs", metavar="PAIRS.csv")
    p.add_argument("--settings", metavar="PATH", help="rig settings file to update")
    p.add_argument("--actuator", choices=["silicone", "mckibben"], help="defaults when the settings are new")
    p.add_argument("--out", metavar="PATH", help="write the settings here instead (default: --settings)")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("register", help="fit the tracker -> robot base transform (Kabsch/Horn)",
                       description="Fit the rigid transform from the tracker frame to the robot base from "
                       "reference points measured in both (a CSV with columns tracker_x,tracker_y,tracker_z,"
                       "base_x,base_y,base_z in mm, optional name; at least 3 non-collinear points). "
                       "Prints each point's residual and the RMS; stores it in the rig settings.")
    p.add_argument("points", metavar="POINTS.csv")
    p.add_argument("--from-frame", default="tracker", help="name of the tracker frame (default tracker)")
    p.add_argument("--to-frame", default="base", help="name of the robot base frame (default base)")
    p.add_argument("--settings", metavar="PATH", help="rig settings file to update")
    p.add_argument("--actuator", choices=["silicone", "mckibben"], help="defaults when the settings are new")
    p.add_argument("--out", metavar="PATH", help="write the settings here instead (default: --settings)")
    p.set_defaults(func=cmd_register)

    p = sub.add_parser("characterize", help="the thesis' characterization figures and summary of a run",
                       description="From a run (a data set with the plan's tag columns, or a folder with "
                       "data.csv): elongation, one- and two-chamber bending (xz, yz, xy views), workspace "
                       "ranges with three views, the repeatability histogram (94 % bound, maximum), as "
                       "PNGs and summary.md.")
    p.add_argument("run", metavar="RUN")
    p.add_argument("--settings", metavar="PATH", help="rig settings (pressure line, module type)")
    p.add_argument("--actuator", choices=["silicone", "mckibben"],
                   help="module the thesis' figures are compared with (default: the settings', silicone)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: RUN/characterization, or "
                   "<data>_characterization beside a CSV)")
    p.set_defaults(func=cmd_characterize)
