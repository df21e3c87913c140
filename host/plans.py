"""Sampling plans: which valve digits to visit, in which order, when collecting static samples.

The thesis' plans (sections 4.1.1, 4.2.2): the permutation grid (20 levels per actuator -> 8000
samples), uniform random inputs, the repeatability protocol of eq. (4.2) (rest -> A -> random ->
A -> ..., 20 visits to each of 9 points) and the characterization patterns of section 4.2.2 (all
chambers together, one chamber, two adjacent chambers, each over 11 levels from 0 to the limit).

`permutation_grid` and `uniform_random` give bare input arrays (the demo and `host simulate` use
them). The `*_plan` builders give a `Plan`: every step in order with tags saying what it is
for, plus the parameters, seed, per-channel limits and dwell, so that it can be reviewed
(samples, rig time) before a run and its tags exported as columns of the data set.

Plan file (CSV, written by `save_plan`, read by `load_plan`)::

    # softarm plan 1
    # kind: characterization
    # parameters: {"levels": 11, "workspace_levels": 20, "repeat_points": 9, "visits": 20}
    # seed: 0
    # actuator: silicone
    # limits: 82 82 82
    # dwell_s: 5
    # steps: 8437
    # units: digits
    step,u0,u1,u2,pattern,level,visit
    0,0,0,0,elongation,0,-1
    1,8,8,8,elongation,1,-1
    ...

``step`` counts from 0 in execution order, ``u0..u{N-1}`` are integer digits within the limits
(0..limit per channel). Tags, as plain columns: ``pattern`` is one of grid, random, rest,
repeat-<k> (the k-th point A of eq. 4.2), elongation, chamber<i>, chambers<i><j>; ``level`` is the
level index 0..L-1 of a characterization pattern; ``visit`` is the visit index 0..V-1 of a
repeatability point; -1 means "does not apply". The file is also a valid inputs file for
`host.data.load_dataset(path, columns="inputs")` (the tags come back as extra columns).
"""
from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

PLAN_HEADER = "softarm plan 1"
TAG_COLUMNS = ("pattern", "level", "visit")
NOT_APPLICABLE = -1
GRID_ORDERS = ("product", "shuffled")
MAX_DIGIT = 255
# The most steps a plan may have: 1,000,000 samples of 5 s are two months at the robot, and the
# plan's arrays (digits and tags) about 50 MB; host simulate caps its data sets the same.
MAX_PLAN_STEPS = 1_000_000


class PlanError(ValueError):
    """A sampling plan cannot be built from the given parameters, or a plan file is unusable."""


def _bounds(low, high):
    low = np.atleast_1d(np.asarray(low, dtype=float))
    high = np.atleast_1d(np.asarray(high, dtype=float))
    if low.shape != high.shape or low.ndim != 1 or low.size == 0:
        raise PlanError(f"input bounds must be two equal-length vectors, got {low.shape} and {high.shape}")
    if np.any(~np.isfinite(low)) or np.any(~np.isfinite(high)) or np.any(high <= low):
        raise PlanError(f"every input needs low < high, got low={low.tolist()} high={high.tolist()}")
    return low, high


def _is_int(value):
    return not isinstance(value, bool) and isinstance(value, (int, np.integer))


def _levels_per_input(levels, n_inputs):
    per_input = [levels] * n_inputs if _is_int(levels) or np.ndim(levels) == 0 else list(levels)
    if len(per_input) != n_inputs:
        raise PlanError(f"{len(per_input)} level counts for {n_inputs} inputs")
    for value in per_input:
        if not _is_int(value) or value < 2:
            raise PlanError(f"levels must be an integer >= 2, got {value!r}")
    return [int(v) for v in per_input]


def grid_axes(low, high, levels, integer=False):
    """The equally spaced values of each input, one array per input (``levels``: one count for
    every input or one per input)."""
    low, high = _bounds(low, high)
    per_input = _levels_per_input(levels, low.size)
    axes = [np.linspace(lo, hi, n) for lo, hi, n in zip(low, high, per_input)]
    if integer:
        axes = [np.round(a) for a in axes]
        for i, a in enumerate(axes):
            if np.unique(a).size != a.size:
                raise PlanError(f"{a.size} levels do not fit as distinct integers in input {i} "
                                f"range {low[i]:g}..{high[i]:g}")
    return axes


def permutation_grid(low, high, levels, integer=False):
    """Every combination of equally spaced values per actuator, (prod(levels), N), in product
    order (the last input changes fastest).

    ``levels``: one count for every actuator or one per actuator. Thesis: 20 levels over 3
    actuators -> 8000 samples. With ``integer`` the levels are rounded to whole digits and must
    stay distinct.
    """
    axes = grid_axes(low, high, levels, integer)
    return np.array(list(itertools.product(*axes)), dtype=float)


def uniform_random(low, high, n_samples, integer=False, seed=None):
    """``n_samples`` inputs drawn uniformly in [low, high] per actuator, (n_samples, N).

    With ``integer`` the draws are whole digits, low..high inclusive.
    """
    low, high = _bounds(low, high)
    if not _is_int(n_samples) or n_samples < 1:
        raise PlanError(f"number of samples must be an integer >= 1, got {n_samples!r}")
    rng = np.random.default_rng(seed)
    if integer:
        return rng.integers(np.ceil(low).astype(int), np.floor(high).astype(int) + 1,
                            size=(int(n_samples), low.size)).astype(float)
    return rng.uniform(low, high, size=(int(n_samples), low.size))


# ----------------------------------------------------------------------------- plans
@dataclass
class Plan:
    """Every step of a run in order: digits and tags, with what the plan was made from."""

    digits: np.ndarray   # (n, N) integer digits
    pattern: np.ndarray  # (n,) str
    level: np.ndarray    # (n,) int, -1 where it does not apply
    visit: np.ndarray    # (n,) int, -1 where it does not apply
    kind: str
    limits: tuple        # highest digit per channel
    dwell_s: float
    parameters: dict = field(default_factory=dict)
    seed: int | None = None
    actuator: str = "silicone"
    source: str | None = None

    def __post_init__(self):
        self.digits = np.asarray(self.digits, dtype=np.int64).reshape(len(self.digits), -1)
        n = len(self.digits)
        self.pattern = np.asarray(self.pattern, dtype=object)
        self.level = np.asarray(self.level, dtype=np.int64)
        self.visit = np.asarray(self.visit, dtype=np.int64)
        if not (self.pattern.shape == self.level.shape == self.visit.shape == (n,)):
            raise PlanError(f"{n} steps but {self.pattern.shape}, {self.level.shape}, "
                            f"{self.visit.shape} tags")
        self.limits = tuple(int(v) for v in self.limits)
        if len(self.limits) != self.digits.shape[1]:
            raise PlanError(f"{len(self.limits)} limits for {self.digits.shape[1]} channels")
        if not self.dwell_s > 0:
            raise PlanError(f"dwell must be a positive number of seconds, got {self.dwell_s!r}")

    def __len__(self):
        return len(self.digits)

    @property
    def n_channels(self) -> int:
        return self.digits.shape[1]

    @property
    def duration_s(self) -> float:
        return len(self) * float(self.dwell_s)

    def counts(self) -> dict:
        """Steps per pattern, in the order the patterns first appear."""
        names, first, counts = np.unique(self.pattern.astype(str), return_index=True, return_counts=True)
        order = np.argsort(first)
        return {str(names[i]): int(counts[i]) for i in order}

    def tags(self) -> dict:
        """The tag columns (with ``step``) as a data set's extra columns."""
        return {"step": np.arange(len(self)), "pattern": self.pattern.astype(str),
                "level": self.level, "visit": self.visit}


def _plan_limits(limits):
    limits = [int(v) for v in np.atleast_1d(limits)]
    if not limits or any(not 1 <= v <= MAX_DIGIT for v in limits):
        raise PlanError(f"limits must be digits 1..{MAX_DIGIT}, one per channel, got {limits}")
    return tuple(limits)


def _tags(n, pattern, level=NOT_APPLICABLE, visit=NOT_APPLICABLE):
    return (np.full(n, pattern, dtype=object), np.broadcast_to(level, (n,)).astype(np.int64),
            np.broadcast_to(visit, (n,)).astype(np.int64))


def _check_steps(steps: int, what: str) -> None:
    """Refuse a plan of more than MAX_PLAN_STEPS before any array is made (Python integers: a
    count like 4^20 does not overflow)."""
    if steps > MAX_PLAN_STEPS:
        raise PlanError(f"{what} give {steps:,} steps; a plan holds at most {MAX_PLAN_STEPS:,}")


def grid_plan(limits, levels=20, order="product", seed=None, dwell_s=5.0, actuator="silicone"):
    """The permutation grid from 0 to each channel's limit (``levels`` per channel or one count
    for all), in product order (the thesis' run: the last channel changes fastest) or shuffled."""
    limits = _plan_limits(limits)
    if order not in GRID_ORDERS:
        raise PlanError(f"grid order must be one of {', '.join(GRID_ORDERS)}, got {order!r}")
    per_channel = _levels_per_input(levels, len(limits))
    _check_steps(math.prod(int(v) for v in per_channel),
                 f"{' x '.join(map(str, per_channel))} grid levels on {len(limits)} channels")
    U = permutation_grid(np.zeros(len(limits)), limits, per_channel, integer=True)
    if order == "shuffled":
        U = U[np.random.default_rng(seed).permutation(len(U))]
    return Plan(U, *_tags(len(U), "grid"), kind="grid", limits=limits, dwell_s=dwell_s,
                parameters={"levels": per_channel, "order": order}, seed=seed, actuator=actuator)


def random_plan(limits, samples=8000, seed=None, dwell_s=5.0, actuator="silicone"):
    """``samples`` uniformly random integer digits, 0..limit per channel."""
    limits = _plan_limits(limits)
    if _is_int(samples):
        _check_steps(int(samples), f"{int(samples):,} random samples")
    U = uniform_random(np.zeros(len(limits)), limits, samples, integer=True, seed=seed)
    return Plan(U, *_tags(len(U), "random"), kind="random", limits=limits, dwell_s=dwell_s,
                parameters={"samples": int(samples)}, seed=seed, actuator=actuator)


def adjacent_pairs(n_channels):
    """Adjacent chamber pairs around the module (i, i+1 mod N); none below 3 chambers, where
    two chambers together are all of them."""
    if n_channels < 3:
        return []
    return [tuple(sorted((i, (i + 1) % n_channels))) for i in range(n_channels)]


def repeatability_points(limits, n_points=9, levels=20, seed=None):
    """Points A of eq. (4.2) as the thesis chose them: in turn an elongation, a one-chamber and a
    two-adjacent-chamber input, each at a random non-zero level of the ``levels`` grid."""
    limits = _plan_limits(limits)
    if not _is_int(n_points) or n_points < 1:
        raise PlanError(f"repeatability needs at least 1 point, got {n_points!r}")
    axes = grid_axes(np.zeros(len(limits)), limits, levels, integer=True)
    rng = np.random.default_rng(seed)
    kinds = ["elongation"]
    if len(limits) >= 2:
        kinds.append("chamber")
    if adjacent_pairs(len(limits)):
        kinds.append("chambers")
    points = []
    for k in range(int(n_points)):
        kind = kinds[k % len(kinds)]
        active = {"elongation": list(range(len(limits))),
                  "chamber": [int(rng.integers(len(limits)))],
                  "chambers": list(adjacent_pairs(len(limits))[rng.integers(len(limits))])}[kind]
        level = int(rng.integers(1, min(a.size for a in axes)))
        point = np.zeros(len(limits))
        point[active] = [axes[c][level] for c in active]
        points.append(point)
    return np.array(points)


def repeatability_plan(limits, points=9, visits=20, seed=None, random_levels=20, chosen=None,
                       dwell_s=5.0, actuator="silicone"):
    """Eq. (4.2) for each point A: rest -> A -> random -> A -> ... -> A, ``visits`` visits to A
    with a random input between consecutive visits.

    The points are ``chosen`` (digits, (P, N)) or drawn by `repeatability_points`; the random
    inputs between visits come from the ``random_levels`` permutation grid, as the thesis drew
    them from its workspace data set, never equal to A.
    """
    limits = _plan_limits(limits)
    if not _is_int(visits) or visits < 2:
        raise PlanError(f"repeatability needs at least 2 visits per point, got {visits!r}")
    if _is_int(random_levels) and _is_int(points):
        _check_steps(int(random_levels) ** len(limits),
                     f"{random_levels} random levels on {len(limits)} channels (the pool of random inputs)")
        _check_steps(2 * int(visits) * (len(chosen) if chosen is not None else int(points)),
                     f"{points} points x {visits} visits")
    rng = np.random.default_rng(seed)
    if chosen is None:
        chosen = repeatability_points(limits, points, random_levels, seed=rng)
    chosen = np.atleast_2d(np.asarray(chosen, dtype=float))
    if chosen.shape[1] != len(limits):
        raise PlanError(f"repeatability point has {chosen.shape[1]} digits for {len(limits)} channels")
    if np.any(chosen != np.round(chosen)) or np.any(chosen < 0) or np.any(chosen > limits):
        raise PlanError(f"repeatability points must be integer digits within 0..{list(limits)}")
    pool = permutation_grid(np.zeros(len(limits)), limits, random_levels, integer=True)
    n_random = int(visits) - 1
    digits, pattern, level, visit = [], [], [], []
    for k, point in enumerate(chosen):
        candidates = pool[np.any(pool != point, axis=1)]
        randoms = candidates[rng.choice(len(candidates), size=n_random, replace=len(candidates) < n_random)]
        rows = [np.zeros(len(limits)), point]
        for r in randoms:
            rows += [r, point]
        digits += rows
        pattern += ["rest", f"repeat-{k}"] + ["random", f"repeat-{k}"] * n_random
        visit += [NOT_APPLICABLE, 0] + [v for i in range(1, n_random + 1) for v in (NOT_APPLICABLE, i)]
        level += [NOT_APPLICABLE] * len(rows)
    parameters = {"points": chosen.astype(int).tolist(), "visits": int(visits),
                  "random_levels": int(random_levels)}
    return Plan(np.array(digits), pattern, level, visit, kind="repeatability", limits=limits,
                dwell_s=dwell_s, parameters=parameters, seed=seed, actuator=actuator)


def pattern_plan(limits, levels=11, dwell_s=5.0, actuator="silicone"):
    """Section 4.2.2 A-C: all chambers together (elongation), each chamber alone, each pair of
    adjacent chambers; every pattern over ``levels`` equally spaced digits from 0 to the limit."""
    limits = _plan_limits(limits)
    n = len(limits)
    if not _is_int(levels) or levels < 2:
        raise PlanError(f"pattern levels must be an integer >= 2, got {levels!r}")
    _check_steps(int(levels) * (1 + 2 * n), f"{levels} levels per pattern on {n} channels")
    ramps = grid_axes(np.zeros(n), limits, levels, integer=True)
    patterns = [("elongation", list(range(n)))]
    if n >= 2:
        patterns += [(f"chamber{i}", [i]) for i in range(n)]
    patterns += [(f"chambers{i}{j}", [i, j]) for i, j in adjacent_pairs(n)]
    digits, pattern, level = [], [], []
    for name, active in patterns:
        block = np.zeros((int(levels), n))
        for c in active:
            block[:, c] = ramps[c]
        digits.append(block)
        pattern += [name] * int(levels)
        level += list(range(int(levels)))
    return Plan(np.vstack(digits), pattern, level, np.full(len(pattern), NOT_APPLICABLE),
                kind="patterns", limits=limits, dwell_s=dwell_s, parameters={"levels": int(levels)},
                actuator=actuator)


def concatenate(plans, kind, parameters, seed=None):
    """One plan running ``plans`` one after the other (same channels, limits and dwell)."""
    first = plans[0]
    for other in plans[1:]:
        if other.limits != first.limits or other.dwell_s != first.dwell_s:
            raise PlanError("plans to join need the same limits and dwell")
    return Plan(np.vstack([p.digits for p in plans]), np.concatenate([p.pattern for p in plans]),
                np.concatenate([p.level for p in plans]), np.concatenate([p.visit for p in plans]),
                kind=kind, limits=first.limits, dwell_s=first.dwell_s, parameters=parameters,
                seed=seed, actuator=first.actuator)


def characterization_plan(limits, levels=11, workspace_levels=20, repeat_points=9, visits=20,
                          seed=None, dwell_s=5.0, actuator="silicone"):
    """Section 4.2.2 in the thesis' order: the patterns (A-C, ``levels`` each), the workspace
    grid (D, ``workspace_levels`` per channel; 0 leaves it out) and the repeatability protocol (E,
    ``repeat_points`` x ``visits``; 0 points leaves it out, random inputs from the workspace grid)."""
    parts = [pattern_plan(limits, levels, dwell_s, actuator)]
    if workspace_levels:
        parts.append(grid_plan(limits, workspace_levels, dwell_s=dwell_s, actuator=actuator))
    if repeat_points:
        parts.append(repeatability_plan(limits, repeat_points, visits, seed=seed,
                                        random_levels=workspace_levels or 20, dwell_s=dwell_s,
                                        actuator=actuator))
    parameters = {"levels": int(levels), "workspace_levels": int(workspace_levels),
                  "repeat_points": int(repeat_points), "visits": int(visits)}
    if repeat_points:
        parameters["points"] = parts[-1].parameters["points"]
    return concatenate(parts, "characterization", parameters, seed)


# ----------------------------------------------------------------------------- review
def format_duration(seconds: float) -> str:
    """'11 h 7 min' from an hour on (rounded to the minute), '6 min 25 s' below, '40 s' below a minute."""
    seconds = float(seconds)
    if seconds >= 3600:
        minutes = int(round(seconds / 60.0))
        return f"{minutes // 60} h {minutes % 60} min"
    whole = int(round(seconds))
    if whole >= 60:
        return f"{whole // 60} min {whole % 60} s"
    return f"{seconds:.3g} s"


def review(plan: Plan, pressure=None) -> str:
    """What a person checks before a run: samples, rig time at the dwell, steps per pattern,
    limits (in digits, and in bar and Pa through the pressure line, default eq. 4.1)."""
    from host.calibration import THESIS_LINE

    line = pressure or THESIS_LINE
    seed = "none" if plan.seed is None else plan.seed
    limits_bar = line.to_bar(plan.limits)
    text = [f"plan: {plan.kind} ({json.dumps(plan.parameters)}), seed {seed}"
            + (f", file {plan.source}" if plan.source else ""),
            f"module: {plan.actuator}, {plan.n_channels} channels, limits "
            f"{' '.join(str(v) for v in plan.limits)} digits = "
            f"{' '.join(f'{b:.3f}' for b in limits_bar)} bar = "
            f"{' '.join(f'{b * 1e5:.0f}' for b in limits_bar)} Pa ({line.source})",
            f"{len(plan)} samples x {plan.dwell_s:g} s = {format_duration(plan.duration_s)}",
            "steps per pattern:"]
    width = max(len(name) for name in plan.counts())
    text += [f"  {name:<{width}s} {count:6d}" for name, count in plan.counts().items()]
    used = plan.digits.max(axis=0) if len(plan) else np.zeros(plan.n_channels)
    text.append(f"highest digit used per channel: {' '.join(str(int(v)) for v in used)}")
    return "\n".join(text)


def check_against_rig(plan: Plan, settings) -> None:
    """Refuse a plan the rig's settings cannot run: other channel count, digits above its limits."""
    where = plan.source or "plan"
    if plan.n_channels != settings.channels:
        raise PlanError(f"{where}: {plan.n_channels} channels, the rig ({settings.source or 'settings'}) "
                        f"has {settings.channels}")
    over = plan.digits > np.asarray(settings.limits)
    if over.any():
        step, channel = np.argwhere(over)[0]
        raise PlanError(f"{where}: step {step} sets channel {channel} to {plan.digits[step, channel]}, "
                        f"above the rig's limit {settings.limits[channel]} ({settings.source or 'settings'})")


# ----------------------------------------------------------------------------- plan files
def save_plan(plan: Plan, path) -> None:
    """Write the plan file described in the module docstring."""
    names = [f"u{i}" for i in range(plan.n_channels)]
    lines = [f"# {PLAN_HEADER}", f"# kind: {plan.kind}",
             f"# parameters: {json.dumps(plan.parameters, separators=(', ', ': '))}",
             f"# seed: {'none' if plan.seed is None else plan.seed}", f"# actuator: {plan.actuator}",
             f"# limits: {' '.join(str(v) for v in plan.limits)}", f"# dwell_s: {plan.dwell_s:g}",
             f"# steps: {len(plan)}", "# units: digits", ",".join(["step"] + names + list(TAG_COLUMNS))]
    for step in range(len(plan)):
        lines.append(",".join([str(step)] + [str(int(v)) for v in plan.digits[step]]
                              + [str(plan.pattern[step]), str(int(plan.level[step])),
                                 str(int(plan.visit[step]))]))
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def _int_cell(text, what, where):
    try:
        return int(text)
    except ValueError:
        raise PlanError(f"{where}: {what} {text!r} is not an integer") from None


def load_plan(path) -> Plan:
    """Read and check a plan file; every problem names the file and the line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanError(f"{path}: plan file not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise PlanError(f"{path}: cannot read plan file ({error})") from None
    lines = text.splitlines()
    if not lines or lines[0].strip() != f"# {PLAN_HEADER}":
        raise PlanError(f"{path}, line 1: not a plan file (expected '# {PLAN_HEADER}')")
    meta, number = {}, 1
    while number < len(lines) and lines[number].startswith("#"):
        key, _, value = lines[number][1:].partition(":")
        meta[key.strip()] = (value.strip(), number + 1)
        number += 1
    required = ("kind", "parameters", "seed", "actuator", "limits", "dwell_s", "steps")
    missing = [key for key in required if key not in meta]
    if missing:
        raise PlanError(f"{path}, line {number}: missing header line(s) {', '.join('# ' + k + ':' for k in missing)}")

    def header(key):
        return meta[key][0], f"{path}, line {meta[key][1]}"

    value, where = header("parameters")
    try:
        parameters = json.loads(value)
    except json.JSONDecodeError:
        raise PlanError(f"{where}: parameters are not JSON") from None
    value, where = header("seed")
    seed = None if value == "none" else _int_cell(value, "seed", where)
    value, where = header("limits")
    limits = [_int_cell(v, "limit", where) for v in value.split()]
    if not limits or any(not 1 <= v <= MAX_DIGIT for v in limits):
        raise PlanError(f"{where}: limits must be digits 1..{MAX_DIGIT}, got {value!r}")
    value, where = header("dwell_s")
    try:
        dwell_s = float(value)
    except ValueError:
        dwell_s = float("nan")
    if not (np.isfinite(dwell_s) and dwell_s > 0):
        raise PlanError(f"{where}: dwell_s must be a positive number of seconds, got {value!r}")
    value, where = header("steps")
    steps = _int_cell(value, "steps", where)

    if number >= len(lines):
        raise PlanError(f"{path}, line {number + 1}: no column header")
    expected = ["step"] + [f"u{i}" for i in range(len(limits))] + list(TAG_COLUMNS)
    columns = [c.strip() for c in lines[number].split(",")]
    if columns != expected:
        raise PlanError(f"{path}, line {number + 1}: columns {','.join(columns)}, expected {','.join(expected)}")
    digits, pattern, level, visit = [], [], [], []
    for line_number, line in enumerate(lines[number + 1:], start=number + 2):
        if not line.strip():
            continue
        where = f"{path}, line {line_number}"
        cells = [c.strip() for c in line.split(",")]
        if len(cells) != len(expected):
            raise PlanError(f"{where}: {len(cells)} fields, header has {len(expected)}")
        if _int_cell(cells[0], "step", where) != len(digits):
            raise PlanError(f"{where}: step {cells[0]}, expected {len(digits)} (steps count from 0 in order)")
        row = [_int_cell(c, f"digit u{i}", where) for i, c in enumerate(cells[1:1 + len(limits)])]
        for i, v in enumerate(row):
            if not 0 <= v <= limits[i]:
                raise PlanError(f"{where}: u{i} = {v} outside 0..{limits[i]} (the plan's limit)")
        name = cells[1 + len(limits)]
        if not name:
            raise PlanError(f"{where}: empty pattern")
        tags = [_int_cell(c, t, where) for c, t in zip(cells[2 + len(limits):], TAG_COLUMNS[1:])]
        if min(tags) < NOT_APPLICABLE:
            raise PlanError(f"{where}: level and visit are indices >= 0, or -1 where they do not apply")
        digits.append(row)
        pattern.append(name)
        level.append(tags[0])
        visit.append(tags[1])
    if len(digits) != steps:
        raise PlanError(f"{path}: the header says {steps} steps, the file has {len(digits)}")
    if not digits:
        raise PlanError(f"{path}: the plan has no steps")
    kind, _ = header("kind")
    actuator, _ = header("actuator")
    return Plan(np.array(digits), pattern, level, visit, kind=kind, limits=tuple(limits),
                dwell_s=dwell_s, parameters=parameters, seed=seed, actuator=actuator, source=str(path))
