"""`host` commands of the learning side: simulate, train, fk, ik, trajectory, study, demo."""
from __future__ import annotations

import argparse

import sys

import numpy as np

from host.cli.common import (TRAJECTORY_SHAPES, CommandError, add_trajectory_shape_arguments,
                             fraction, fraction_up_to_one, int_in_range, int_list_up_to, n_jobs,
                             noise_mm, out_folder, out_path, outside_threshold_mm, positive_int,
                             positive_noise_mm, random_seed, trajectory_shape_from_args,
                             write_columns)
from host.data import INPUT_UNITS
from host.firmware_constants import MAX_CANDIDATES, MAX_REFINE_ITERATIONS, SILICONE_MAX_DIGIT
from host.learn.limits import MAX_CLUSTERS, MAX_ORDER

MAX_SAMPLES = 1_000_000  # simulate: 24 MB of inputs and as much of tips; the thesis took 8000
STUDY_FILES = ("study.csv", "study.md", "error_vs_order.png", "criterion.png")
def cmd_simulate(args):
    from host.data import Dataset, input_names, output_names, save_dataset
    from host.plans import permutation_grid, uniform_random
    from host.sim import SimulatedTracker, make_robot, sigma_for_fraction_within

    out = out_path(args.out)
    robot = make_robot(args.robot)
    if args.plan == "grid" and args.levels ** robot.n_inputs > MAX_SAMPLES:
        raise CommandError(f"argument --levels: {args.levels} levels give {args.levels ** robot.n_inputs} "
                           f"samples, at most {MAX_SAMPLES}")
    if args.noise_94_within is not None:
        sigma = sigma_for_fraction_within(args.noise_94_within, 0.94)
    else:
        sigma = args.noise
    if args.plan == "grid":
        U = permutation_grid(robot.input_low, robot.input_high, args.levels, robot.integer_inputs)
    else:
        U = uniform_random(robot.input_low, robot.input_high, args.samples, robot.integer_inputs,
                           seed=args.seed)
    S = SimulatedTracker(robot, sigma, seed=args.seed).measure(U)
    unit, described = ("digits", "valve digits") if robot.integer_inputs else ("mm", "actuator lengths in mm")
    ds = Dataset(inputs=U, outputs=S, input_names=input_names(3), output_names=output_names(1),
                 integer_inputs=robot.integer_inputs, input_unit=unit,
                 comments=[f"simulated robot: {args.robot}; inputs: {described}; tip in mm",
                           f"plan: {args.plan}; noise sigma per axis: {sigma:.6g} mm; seed: {args.seed}"])
    save_dataset(ds, out)
    print(f"wrote {len(U)} samples ({args.robot}, {args.plan}, noise sigma {sigma:.4g} mm) to {out}")


def _inverse_error_text(value, unit):
    from host.data import input_unit_label, input_unit_to_pa

    to_pa = input_unit_to_pa(unit)
    return f"{value:.4g} {input_unit_label(unit)}" + (f" = {value * to_pa:.1f} Pa" if to_pa else "")


def _samples_needed(n_train_needed, train_fraction):
    """Fewest data rows whose training split (round(fraction * n)) holds n_train_needed."""
    n = int(np.ceil(n_train_needed / train_fraction))
    while n > 1 and round(train_fraction * (n - 1)) >= n_train_needed:
        n -= 1
    return n


def _training_rows(ds, train_fraction, seed):
    """(train, validation) row indices; every row trains when the fraction is 1."""
    from host.data import DataError
    from host.study import split_indices

    n = len(ds)
    if train_fraction == 1:
        return np.arange(n), np.arange(0)
    n_train = round(train_fraction * n)
    if not 1 <= n_train < n:
        raise DataError(ds.source, None, f"{n} sample(s): --train-fraction {train_fraction:g} "
                        "leaves an empty training or validation set (--train-fraction 1 trains "
                        "on every sample)")
    return split_indices(n, train_fraction, 0, seed)


def cmd_train(args):
    from host.data import DataError, load_dataset
    from host.learn import ClusteringError, LocalPolynomialKinematics
    from host.model_file import file_sha256, save_model
    from host.study import mean_euclidean

    out = out_path(args.out, inputs=[args.data])
    est = LocalPolynomialKinematics(n_clusters=args.clusters, order=args.order,
                                    ik_order=args.ik_order, select=args.select,
                                    neighbourhood=args.neighbourhood,
                                    output_clamp=args.output_clamp, random_state=args.seed,
                                    n_candidates=args.candidates, refine=args.refine,
                                    quantize=args.quantize,
                                    refine_iterations=args.refine_iterations)
    ds = load_dataset(args.data, input_unit=args.input_units)
    train, val = _training_rows(ds, args.train_fraction, args.seed)
    need = est.min_samples(ds.n_inputs)
    split = ("all of them train" if args.train_fraction == 1
             else f"the {args.train_fraction:g} training split holds {len(train)}")
    if len(train) < need:
        more = ("" if args.train_fraction == 1 else
                f"; give at least {_samples_needed(need, args.train_fraction)} samples at "
                f"--train-fraction {args.train_fraction:g}")
        raise DataError(ds.source, None, f"{len(ds)} sample(s), {split}; {args.clusters} cluster(s) "
                        f"of order {max(args.order, args.ik_order or 0)} need at least {need} "
                        f"training samples (k_min, eq. 2.41){more}")
    try:
        est.fit(ds.inputs[train], ds.outputs[train])
    except ClusteringError as error:
        raise DataError(ds.source, None, f"{error} ({len(ds)} samples, {split})") from None
    fwd = inv = None
    if len(val):
        fwd = mean_euclidean(est.predict(ds.inputs[val]), ds.outputs[val])
        inv = mean_euclidean(est.inverse(ds.outputs[val]), ds.inputs[val])
    metadata = {
        "input_names": list(ds.input_names), "output_names": list(ds.output_names),
        "input_unit": ds.input_unit,
        "input_low": ds.inputs[train].min(axis=0).tolist(),
        "input_high": ds.inputs[train].max(axis=0).tolist(),
        "data_file": str(args.data), "data_sha256": file_sha256(args.data), "seed": args.seed,
        "train_fraction": args.train_fraction, "n_train": int(len(train)),
        "validation_forward_mm": fwd, "validation_inverse_input_units": inv,
    }
    model_id = save_model(est, out, metadata=metadata)
    if len(val):
        print(f"validation ({len(val)} samples): forward {fwd:.4g} mm, "
              f"inverse {_inverse_error_text(inv, ds.input_unit)}")
    else:
        print(f"trained on all {len(train)} samples (--train-fraction 1): no validation errors; "
              "validate on separate data (host fk / host ik)")
    if ds.input_unit is None and ds.integer_inputs:
        print("note: the inputs are whole numbers but nothing says what they are; a '# units: "
              "digits' (or steps, mm) line or --input-units gives Pa for digits and integer ik output")
    print(f"wrote model {model_id} to {out}")


def _load_model(path):
    from host.model_file import load_model
    return load_model(path)


def _model_unit(path, meta, override):
    """The input unit: --input-units, else the one the model file records (or None)."""
    from host.data import check_input_unit

    if override is not None:
        return override
    return check_input_unit(meta.get("input_unit"), f"{path}: metadata input_unit")


def _read_for_model(path, columns, meta):
    """Input or target columns of a CSV, checked against the counts the model was trained on."""
    from host.data import load_dataset

    ds = load_dataset(path, columns=columns)
    names = ds.input_names if columns == "inputs" else ds.output_names
    expected = meta.get("input_names" if columns == "inputs" else "output_names")
    if expected and len(names) != len(expected):
        what = ("input columns, the model takes" if columns == "inputs"
                else "target columns, the model gives")
        raise CommandError(f"{path}: {len(names)} {what} {len(expected)}")
    return ds


def cmd_fk(args):
    out = out_path(args.out, inputs=[args.model, args.inputs])
    est, meta = _load_model(args.model)
    ds = _read_for_model(args.inputs, "inputs", meta)
    unit = _model_unit(args.model, meta, None)
    if ds.input_unit and unit and ds.input_unit != unit:
        raise CommandError(f"{args.inputs}: the inputs are {ds.input_unit} ('# units:' line), "
                           f"the model {args.model} was trained on {unit}")
    S, clamped = est.predict(ds.inputs, return_clamped=True)
    write_columns(out, meta.get("output_names") or ["x", "y", "z"], S)
    if clamped.any():
        low, high = est.scaling_.input_min, est.scaling_.input_max
        outside = int(np.any((ds.inputs < low) | (ds.inputs > high), axis=1).sum())
        print(f"warning: {int(clamped.sum())} of {len(S)} predicted tips were clamped to the "
              f"trained output range (eq. 2.31, output_clamp {est.output_clamp!r}); {outside} "
              f"input row(s) lie outside the trained inputs", file=sys.stderr)
    print(f"wrote {len(S)} tip positions to {out}")


def cmd_ik(args):
    from host.data import input_unit_label, whole_number_unit

    out = out_path(args.out, inputs=[args.model, args.targets])
    est, meta = _load_model(args.model)
    S = _read_for_model(args.targets, "outputs", meta).outputs
    unit = _model_unit(args.model, meta, args.input_units)
    integer = whole_number_unit(unit) and not args.raw
    if args.board:
        U = _board_inverse(args, est, S)
        integer = True
    else:
        quantize = integer and (est.quantize if args.quantize is None else args.quantize)
        U = est.inverse(S, n_candidates=args.candidates, refine=args.refine, quantize=quantize)
    if integer:
        low, high = est.scaling_.input_min, est.scaling_.input_max
        U = np.clip(np.round(U), np.ceil(low), np.floor(high))
    names_out = meta.get("input_names") or [f"u{i}" for i in range(U.shape[1])]
    # The play --dry-run rule: a target whose predicted tip at these inputs misses it by more
    # than the model's own error lies outside what the model was trained on.
    threshold = outside_threshold_mm(meta)
    outside = np.linalg.norm(est.predict(U) - S, axis=1) > threshold
    with open(out, "w", newline="") as handle:
        handle.write(",".join([*names_out, "outside"]) + "\n")
        for row, flag in zip(U, outside):
            cells = [str(int(v)) for v in row] if integer else [repr(float(v)) for v in row]
            handle.write(",".join([*cells, str(int(flag))]) + "\n")
    kind = f"integer set-points ({unit})" if integer else f"inputs ({input_unit_label(unit)})"
    print(f"wrote {len(U)} {kind} to {out} (column outside: 1 where the target lies outside "
          "the trained workspace)")
    if outside.any():
        print(f"warning: {int(outside.sum())} of {len(U)} targets lie outside the trained "
              f"workspace (the model's tip at the written inputs misses them by more than "
              f"{threshold:.2f} mm); column outside flags them", file=sys.stderr)
    if unit is None and not args.raw:
        print("note: the model records no input unit, so the inputs are written as they come; "
              "--input-units digits (or steps) writes integers")


def _board_inverse(args, est, targets):
    """The digits the board answers for the targets: the model's board image, evaluated with the
    board's own float32 numerics (host.board_model.reference) under the given limits."""
    from host.board_model import BoardReference, ExportError, build_image
    from host.model_file import read_model_document
    try:
        image = build_image(est, read_model_document(args.model)["model_id"])
    except ExportError as error:
        raise CommandError(f"{args.model}: --board: the board cannot run this model: {error}") from None
    limits = args.max_digit * image.channels if len(args.max_digit) == 1 else args.max_digit
    if len(limits) != image.channels:
        raise CommandError(f"--max-digit: give 1 or {image.channels} values, got {len(args.max_digit)}")
    answer = BoardReference(image).inverse(targets, limits)
    print(f"board inverse: {', '.join(image.notes[:2]).strip()}; {int(answer.clamped.sum())} of "
          f"{len(targets)} targets clamped")
    return answer.digits.astype(float)


def cmd_trajectory(args):
    out = out_path(args.out)
    points, _ = trajectory_shape_from_args("host trajectory", args.shape, args)
    write_columns(out, ["x", "y", "z"], points)
    print(f"wrote {len(points)} {args.shape} points to {out}")


def cmd_study(args):
    from host.data import DataError, input_unit_label, input_unit_to_pa, load_dataset
    from host.study import StudyError, fittable_combinations, markdown_table, run_study, write_outputs

    out_folder(args.out, files=STUDY_FILES, create=False)
    ds = load_dataset(args.data, min_rows=2, input_unit=args.input_units)
    try:
        fittable_combinations(len(ds), ds.n_inputs, args.clusters, args.orders,
                              args.train_fraction, args.neighbourhood)
    except StudyError as error:
        raise DataError(ds.source, None, f"{error} (--clusters {_listed(args.clusters)}, "
                        f"--orders {_listed(args.orders)})") from None
    out = out_folder(args.out, files=STUDY_FILES)  # made and tried now, before the study runs
    result = run_study(ds.inputs, ds.outputs, args.clusters, args.orders, n_splits=args.splits,
                       train_fraction=args.train_fraction, seed=args.seed, select=args.select,
                       neighbourhood=args.neighbourhood,
                       input_unit_to_pa=input_unit_to_pa(ds.input_unit), n_jobs=args.n_jobs,
                       scheduler=args.scheduler, progress=not args.no_progress)
    unit = input_unit_label(ds.input_unit)
    paths = write_outputs(result, out, unit)
    print(markdown_table(result, unit))
    for kind, path in paths.items():
        print(f"{kind}: {path}")
    if result.pick is None:
        raise DataError(ds.source, None, "no combination could be fitted on every split (the "
                        f"reasons are in {paths['markdown']})")


def _listed(values):
    return ",".join(str(v) for v in values)


def cmd_demo(args):
    from host.pipeline import run_demo
    run_demo(out_root=out_folder(args.out), quick=args.quick, seed=args.seed, n_jobs=args.n_jobs,
             progress=not args.no_progress)


# ----------------------------------------------------------------------------- parser
def add_inverse_arguments(p, training):
    """The inverse's options (issue: candidates, refinement, quantisation-aware digits): saved
    in the model by train, overriding the model's for ik."""
    saved = " (saved in the model)" if training else " (default: the model's)"
    p.add_argument("--candidates", type=int_in_range(1, MAX_CANDIDATES),
                   default=1 if training else None, metavar="C",
                   help="clusters tried per target from the tree's leaf, each scored "
                   "by the forward model" + saved)
    flag = {"action": "store_true"} if training else {"action": argparse.BooleanOptionalAction,
                                                      "default": None}
    p.add_argument("--refine", help="refine the inverse on the forward polynomial (matters when "
                   "--ik-order is below --order)" + saved, **flag)
    p.add_argument("--quantize", help="integer inputs: the best of the 2^N floor/ceiling "
                   "neighbours under the forward model instead of rounding" + saved, **flag)
    if training:
        p.add_argument("--refine-iterations", type=int_in_range(0, MAX_REFINE_ITERATIONS),
                       default=2, metavar="K",
                       help="Levenberg-Marquardt iterations the board runs per candidate on "
                            "its refinement polynomial of order 2 or 3, each started at the "
                            "candidate's order-1 inverse or, where that leaves the cluster's "
                            "range, at its nearest anchor's Newton estimate (an order-1 "
                            "polynomial needs none: its inverse is the order-1 inverse) "
                            "(default 2)")



UNITS_HELP = ("what the inputs are: digits (valve set-points 0-255; errors also in Pa), steps "
              "(motor steps) or mm; overrides the data file's '# units:' line (default: that "
              "line, else unsaid: 'input units', no Pa)")


def register(sub):
    """Add the learning commands to the `host` subparsers."""
    order = int_in_range(1, MAX_ORDER)

    p = sub.add_parser("simulate", help="simulate a robot and write a data set CSV",
                       description="Sample a simulated robot and write a data CSV (u0..u2 then x,y,z "
                       "in mm). bha inputs are actuator lengths in mm (100-300, the thesis' 0.1-0.3 m; "
                       "'# units: mm'); module inputs are integer valve digits 0-82 ('# units: digits').")
    p.add_argument("robot", choices=["bha", "module"])
    p.add_argument("--plan", choices=["grid", "random"], default="grid",
                   help="permutation grid (--levels per actuator) or uniform random (--samples)")
    p.add_argument("--levels", type=positive_int, default=20,
                   help=f"grid levels per actuator (default 20 -> 8000; at most {MAX_SAMPLES} samples)")
    p.add_argument("--samples", type=int_in_range(1, MAX_SAMPLES), default=8000,
                   help="random samples (default 8000)")
    noise = p.add_mutually_exclusive_group()
    noise.add_argument("--noise", type=noise_mm, default=0.0, metavar="MM",
                       help="Gaussian tracker noise sigma per axis in mm (default 0)")
    noise.add_argument("--noise-94-within", type=positive_noise_mm, metavar="MM",
                       help="set sigma so 94%% of samples lie within +-MM per axis (thesis: 6)")
    p.add_argument("--seed", type=random_seed, default=0)
    p.add_argument("--out", required=True, metavar="PATH")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("train", help="train a model file from a data set",
                       description="Fit local polynomial kinematics on a random training split and "
                       "print the validation errors (none with --train-fraction 1, which trains on "
                       "every sample: validate on separate data then).")
    p.add_argument("data", metavar="DATA.csv")
    p.add_argument("--clusters", type=int_in_range(1, MAX_CLUSTERS), default=1)
    p.add_argument("--order", type=order, default=3)
    p.add_argument("--ik-order", type=order, default=None, help="order of the inverse (default: --order)")
    p.add_argument("--select", choices=["tree", "min"], default="tree",
                   help="cluster selection for the inverse: classification tree or minimum error")
    p.add_argument("--train-fraction", type=fraction_up_to_one, default=0.7,
                   help="share of the samples that trains (default 0.7; 1: all, no validation)")
    p.add_argument("--neighbourhood", action="store_true", help="fit clusters with neighbour overlap")
    p.add_argument("--output-clamp", choices=("bounds", "extrapolation"), default="bounds",
                   help="clamp every forward prediction to its cluster's output range (eq. 2.31, "
                        "default) or only where the input lies outside the cluster's inputs")
    p.add_argument("--input-units", choices=INPUT_UNITS, help=UNITS_HELP)
    p.add_argument("--seed", type=random_seed, default=0)
    add_inverse_arguments(p, training=True)
    p.add_argument("--out", required=True, metavar="PATH")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("fk", help="forward kinematics: inputs CSV -> tip CSV",
                       description="Predict tip positions (x,y,z mm) for the u0.. columns of a CSV. "
                       "Warns on stderr when predictions were clamped to the trained output range.")
    p.add_argument("model", metavar="MODEL")
    p.add_argument("inputs", metavar="INPUTS.csv")
    p.add_argument("--out", required=True, metavar="PATH")
    p.set_defaults(func=cmd_fk)

    p = sub.add_parser("ik", help="inverse kinematics: targets CSV -> inputs CSV",
                       description="Inputs (u0..) for the x,y,z targets of a CSV. For models trained "
                       "on digits or steps (the unit the model file records, or --input-units) "
                       "writes rounded integers within the trained range.")
    p.add_argument("model", metavar="MODEL")
    p.add_argument("targets", metavar="TARGETS.csv")
    p.add_argument("--raw", action="store_true", help="write the float inputs, not rounded integers")
    add_inverse_arguments(p, training=False)
    p.add_argument("--board", action="store_true", help="the digits the board will answer: the "
                   "model's board image with the board's own numerics (see host export-model)")
    p.add_argument("--max-digit", type=int_in_range(0, 255), nargs="+",
                   default=[SILICONE_MAX_DIGIT], metavar="D",
                   help="with --board: the board's limit per channel, one value for all "
                        f"(default {SILICONE_MAX_DIGIT}, the silicone module)")
    p.add_argument("--input-units", choices=INPUT_UNITS,
                   help="the model's input unit, overriding the one its file records")
    p.add_argument("--out", required=True, metavar="PATH")
    p.set_defaults(func=cmd_ik)

    p = sub.add_parser("trajectory", help="write trajectory target points (thesis eq. 4.3-4.5)",
                       description="Line: --start, --direction. Circle/lemniscate: --centre, --radius, "
                       "--rotation-x (degrees about x). Points every --spacing mm, at most 10000 "
                       "(the board's limit).")
    p.add_argument("shape", choices=TRAJECTORY_SHAPES)
    add_trajectory_shape_arguments(p)
    p.add_argument("--out", required=True, metavar="PATH")
    p.set_defaults(func=cmd_trajectory)

    p = sub.add_parser("study", help="clusters x orders study over repeated random splits",
                       description="Mean +- std validation errors over repeated random splits for every "
                       "cluster count and order; writes study.csv, study.md and PNG plots into --out "
                       "and reports the pick of the normalised combined criterion (thesis 4.2.3.B). "
                       "Exit code 2 when no combination can be fitted.")
    p.add_argument("data", metavar="DATA.csv")
    p.add_argument("--clusters", type=int_list_up_to(MAX_CLUSTERS), default=[1, 2, 3],
                   help="e.g. 1-16 or 1,2,4 (default 1-3)")
    p.add_argument("--orders", type=int_list_up_to(MAX_ORDER), default=[1, 2, 3, 4],
                   help=f"e.g. 1-6 (default 1-4, at most {MAX_ORDER})")
    p.add_argument("--splits", type=int_in_range(1, 1000), default=10)
    p.add_argument("--train-fraction", type=fraction, default=0.7)
    p.add_argument("--select", choices=["tree", "min"], default="tree")
    p.add_argument("--neighbourhood", action="store_true")
    p.add_argument("--input-units", choices=INPUT_UNITS, help=UNITS_HELP)
    p.add_argument("--seed", type=random_seed, default=0)
    p.add_argument("--n-jobs", type=n_jobs, default=-1,
                   help="joblib workers (default -1: all cores; -2 all but one)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--out", default="study", metavar="PATH", help="output folder (default ./study)")
    p.set_defaults(func=cmd_study)

    p = sub.add_parser("demo", help="end-to-end simulated run: data, study, train, open-loop trajectories",
                       description="Simulate the pneumatic module (8000-sample grid, 0.7 mm noise), study "
                       "a few combinations, train the pick, drive line, circle and figure-8 open loop "
                       "through the noise-free simulator and report the tip errors.")
    p.add_argument("--quick", action="store_true", help="smaller data and study (for tests)")
    p.add_argument("--seed", type=random_seed, default=0)
    p.add_argument("--n-jobs", type=n_jobs, default=-1,
                   help="joblib workers (default -1: all cores; -2 all but one)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--out", default="runs", metavar="PATH", help="parent of the run folder (default ./runs)")
    p.set_defaults(func=cmd_demo)
