"""What every `host` command shares: the one-line user error, argument types, CSV helpers."""
from __future__ import annotations

import argparse
import csv
import os
from pathlib import Path

import numpy as np

from host.firmware_constants import DEFAULT_SPACING_MM

EXIT_BAD_INPUT = 2


class CommandError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of usage + message
        raise CommandError(f"{self.prog}: {message} (see --help)")


# ----------------------------------------------------------------------------- CSV helpers
def write_columns(path, names, values, integer=False):
    """Write a CSV with a header; integers without decimals when ``integer``."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(names)
        for row in values:
            writer.writerow([str(int(v)) for v in row] if integer else [repr(float(v)) for v in row])


# ----------------------------------------------------------------------------- the trained workspace
OUTSIDE_FACTOR = 3.0  # predicted error above 3 x the model's validation error, or above 2 mm:
OUTSIDE_MIN_MM = 2.0  # the target lies outside what the model was trained on


def outside_threshold_mm(metadata) -> float:
    """The predicted tip error (mm) above which a target counts as outside the trained
    workspace (host play --dry-run, host ik), from the model file's validation error."""
    return max(OUTSIDE_MIN_MM, OUTSIDE_FACTOR * (metadata.get("validation_forward_mm") or 0.0))


# ----------------------------------------------------------------------------- output paths
# Writability is tried, not asked: os.access says yes to root everywhere (CI runs as root),
# also on /proc or a read-only file system, where the work would fail only at its end.
def _probe_folder(folder: Path, path: Path, flag: str) -> None:
    """Create and remove a file in `folder`; CommandError naming `path` when it cannot."""
    import tempfile
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-", delete=True):
            pass
    except OSError as error:
        raise CommandError(f"{path}: {flag}: cannot write in {folder} ({error.strerror or error})") from None


def out_path(path, flag="--out", inputs=()):
    """An output file path, checked before any work: its folder exists and takes a file, the
    path is not a folder itself, nor a device or pipe (/dev/full, say; /dev/null is fine), nor
    a file that cannot be overwritten, nor one of `inputs`."""
    path = Path(path)
    for source in inputs:
        if path.exists() and Path(source).exists() and path.samefile(source):
            raise CommandError(f"{path}: {flag} would overwrite the input file {source}")
    if path.is_dir():
        raise CommandError(f"{path}: {flag} is a folder; give a file name")
    folder = path.parent
    if not folder.exists():
        raise CommandError(f"{path}: output folder {folder} does not exist")
    if not folder.is_dir():
        raise CommandError(f"{path}: {folder} is not a folder")
    if path.exists():
        if not path.is_file() and os.path.realpath(path) != os.devnull:
            raise CommandError(f"{path}: {flag} is not a regular file (a device or a pipe); "
                               "give a file name")
        try:
            with open(path, "ab"):
                pass
        except OSError as error:
            raise CommandError(f"{path}: {flag} exists and cannot be overwritten "
                               f"({error.strerror or error})") from None
    else:
        _probe_folder(folder, path, flag)
    return path


def out_folder(path, flag="--out", files=(), create=True):
    """An output folder, made (with its parents) before any work and tried with a probe file;
    none of `files` in it may be a folder. create=False checks what can be checked without
    making anything (a command that still validates its input calls it again after)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise CommandError(f"{path}: {flag} is an existing file; give a folder")
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise CommandError(f"{path}: {existing} is a file, so {flag} cannot be created")
    for name in files:
        if (path / name).is_dir():
            raise CommandError(f"{path / name}: is a folder; {flag} must not hold a folder named {name}")
    if not create:
        return path
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CommandError(f"{path}: {flag}: cannot create the folder ({error.strerror or error})") from None
    _probe_folder(path, path, flag)
    return path


# ----------------------------------------------------------------------------- argument types
def finite_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not np.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


def positive_float(text):
    v = finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return v


def non_negative_float(text):
    v = finite_float(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a number >= 0")
    return v


MAX_NOISE_MM = 1000.0  # tracker noise beyond a metre is no tracker; 1e308 overflowed the draw


def noise_mm(text):
    """Argument type: a tracker noise sigma in mm, 0..MAX_NOISE_MM."""
    v = non_negative_float(text)
    if v > MAX_NOISE_MM:
        raise argparse.ArgumentTypeError(f"{text!r} mm is above the {MAX_NOISE_MM:g} mm a "
                                         "simulated tracker takes")
    return v


def positive_noise_mm(text):
    v = noise_mm(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return v


def fraction(text):
    v = positive_float(text)
    if v >= 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be between 0 and 1")
    return v


def fraction_up_to_one(text):
    """A fraction in (0, 1]: 1 means all of it (e.g. train on every sample)."""
    v = positive_float(text)
    if v > 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be between 0 and 1 (1: every sample)")
    return v


def _integer(text):
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def positive_int(text):
    v = _integer(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be an integer >= 1")
    return v


def int_in_range(low, high):
    """Argument type: an integer low..high."""
    def parse(text):
        v = _integer(text)
        if not low <= v <= high:
            raise argparse.ArgumentTypeError(f"{text!r} must be an integer from {low} to {high}")
        return v
    parse.__name__ = f"integer {low}..{high}"
    return parse


SEED_MAX = 2**31 - 1
random_seed = int_in_range(0, SEED_MAX)
random_seed.__doc__ = "Argument type: a random seed 0..2**31-1 (numpy and scikit-learn take it)."


def n_jobs(text):
    """joblib worker count: n >= 1 workers, or -1 all cores, -2 all but one, ...; never 0."""
    v = _integer(text)
    if v == 0:
        raise argparse.ArgumentTypeError("0 workers cannot run anything: give n >= 1, "
                                         "or -1 for all cores (-2 all but one, ...)")
    return v


INT_LIST_MAX = 10_000


def int_list_up_to(maximum):
    """Argument type: '1-16', '1,2,4' or '3' -> sorted list of ints 1..maximum; a range is
    checked before it is expanded, so '1-20000000' is refused at once."""
    def parse(text):
        values = set()
        try:
            for part in text.split(","):
                if "-" in part:
                    lo, hi = (int(v) for v in part.split("-"))
                    if lo > hi:
                        raise argparse.ArgumentTypeError(f"{text!r}: range {part} is empty")
                    bounds = (lo, hi)
                else:
                    bounds = (int(part),) * 2
                if bounds[0] < 1 or bounds[1] > maximum:
                    raise argparse.ArgumentTypeError(
                        f"{text!r} must contain integers from 1 to {maximum}")
                values.update(range(bounds[0], bounds[1] + 1))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a list like 1-6 or 1,2,4") from None
        return sorted(values)
    parse.__name__ = "integer list"
    return parse


int_list = int_list_up_to(INT_LIST_MAX)
int_list.__doc__ = f"Argument type: '1-16', '1,2,4' or '3' -> sorted ints 1..{INT_LIST_MAX}."


# ----------------------------------------------------------------------------- trajectory shapes
TRAJECTORY_SHAPES = ("line", "circle", "lemniscate")
TRAJECTORY_FLAGS = {"start": "--start", "direction": "--direction", "centre": "--centre",
                    "radius": "--radius", "rotation_x_deg": "--rotation-x", "spacing": "--spacing"}


def add_trajectory_shape_arguments(parser):
    """The flags of the thesis' trajectories (eq. 4.3-4.5), the same on every command."""
    parser.add_argument("--start", type=finite_float, nargs=3, metavar=("X", "Y", "Z"))
    parser.add_argument("--direction", type=finite_float, nargs=3, metavar=("A", "B", "C"))
    parser.add_argument("--centre", type=finite_float, nargs=3, metavar=("X", "Y", "Z"))
    parser.add_argument("--radius", type=positive_float)
    parser.add_argument("--rotation-x", type=finite_float, default=0.0, metavar="DEG")
    parser.add_argument("--spacing", type=positive_float, default=DEFAULT_SPACING_MM, metavar="MM")


def trajectory_shape_from_args(command, shape, args):
    """(targets (n, 3) mm, the shape's parameters) from the shape flags; CommandError names the
    flag that is missing or wrong."""
    from host import trajectory
    if shape == "line":
        if args.start is None or args.direction is None:
            raise CommandError(f"{command} line: needs --start X Y Z and --direction A B C")
        parameters = dict(start=args.start, direction=args.direction, spacing=args.spacing)
    else:
        if args.centre is None or args.radius is None:
            raise CommandError(f"{command} {shape}: needs --centre X Y Z and --radius R")
        parameters = dict(centre=args.centre, radius=args.radius, rotation_x_deg=args.rotation_x,
                          spacing=args.spacing)
    try:
        return trajectory.TRAJECTORIES[shape](**parameters), parameters
    except trajectory.TrajectoryError as error:
        flag = TRAJECTORY_FLAGS.get(error.parameter, error.parameter)
        raise CommandError(f"{command} {shape}: argument {flag}: {error}") from None
