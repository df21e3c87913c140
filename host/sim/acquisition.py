"""Static samples from a simulated robot without the board: each step held for its dwell, the
tracker sampled at the robot's period, the steady reading = mean of the settled end of the dwell.

This is what the acquisition on a rig does (plan step -> digits held -> steady tip), reduced to
arrays: `dwell_readings` for any robot callable, `simulate_run` for a whole plan, with the
plan's tags as columns of the data set (what `host characterize` reads).
"""
from __future__ import annotations

import numpy as np
from tqdm import tqdm

from host.registration import frame_comment

DEFAULT_SAMPLE_PERIOD_S = 0.02  # 50 Hz tracker
SETTLED_S = 1.0                 # the steady reading averages the last second of each dwell
SIMULATED_FRAME = "base"        # the simulators give the tip in the module's base frame


def as_robot(robot):
    """A robot callable (digits (n, N) -> tip (n, 3) mm) from a callable or an object with ``tip``."""
    if callable(robot):
        return robot
    if callable(getattr(robot, "tip", None)):
        return robot.tip
    raise TypeError(f"{robot!r} is neither a robot callable nor has a tip() method")


def dwell_readings(robot, steps, dwell_s, settled_s=SETTLED_S, noise_sigma_mm=0.0, seed=None,
                   chunk_rows=200_000, progress=False):
    """Steady readings (n, 3) mm and true settled tips (n, 3) mm for ``steps`` (n, N) digits.

    A robot with memory (a ``sample_period_s`` attribute) is driven row by row at that period:
    every step's digits for round(dwell_s / period) rows, in order, in batches of whole steps.
    A memoryless robot is evaluated once per step. Tracker noise is Gaussian per axis and per
    sample; the reading is the mean of the samples in the last ``settled_s`` of the dwell, the
    true tip the mean of the noise-free ones.
    """
    steps = np.atleast_2d(np.asarray(steps, dtype=float))
    if not dwell_s > 0 or not settled_s > 0:
        raise ValueError(f"dwell and settled window must be positive, got {dwell_s} s and {settled_s} s")
    robot_fn = as_robot(robot)
    period = getattr(robot_fn, "sample_period_s", None)
    rows_per_step = max(1, int(round(dwell_s / (period or DEFAULT_SAMPLE_PERIOD_S))))
    window = max(1, min(rows_per_step, int(round(settled_s / (period or DEFAULT_SAMPLE_PERIOD_S)))))
    rng = np.random.default_rng(seed)
    sigma = float(noise_sigma_mm)
    if period is None:
        true = robot_fn(steps)
        noise = rng.standard_normal((len(steps), window, 3)).mean(axis=1) * sigma if sigma else 0.0
        return true + noise, true
    true = np.empty((len(steps), 3))
    per_chunk = max(1, chunk_rows // rows_per_step)
    chunks = range(0, len(steps), per_chunk)
    for start in tqdm(chunks, desc="dwells", unit="chunk", disable=not progress or len(chunks) < 2, leave=False):
        block = steps[start:start + per_chunk]
        tips = robot_fn(np.repeat(block, rows_per_step, axis=0)).reshape(len(block), rows_per_step, 3)
        true[start:start + len(block)] = tips[:, -window:, :].mean(axis=1)
    if not sigma:
        return true.copy(), true
    return true + rng.standard_normal((len(steps), window, 3)).mean(axis=1) * sigma, true


def simulate_run(plan, robot=None, noise_sigma_mm=0.7, seed=0, settled_s=SETTLED_S, progress=False):
    """A data set from running ``plan`` on a simulated robot (default: the memoryless module with
    the plan's highest limit): digits, steady readings with noise, the plan's tags as columns,
    comments naming the frame, the plan and the robot."""
    from host.data import Dataset, input_names, output_names
    from host.plans import PlanError
    from host.sim.module import PneumaticModule

    if robot is None:
        robot = PneumaticModule(max_digit=max(plan.limits))
    n_inputs = getattr(robot, "n_inputs", None) or getattr(getattr(robot, "__self__", None), "n_inputs", None)
    if n_inputs is not None and n_inputs != plan.n_channels:
        raise PlanError(f"{plan.source or 'plan'}: {plan.n_channels} channels, the simulated robot has "
                        f"{n_inputs} inputs")
    if hasattr(robot, "reset"):
        robot.reset()
    readings, _ = dwell_readings(robot, plan.digits, plan.dwell_s, settled_s, noise_sigma_mm, seed,
                                 progress=progress)
    robot_name = getattr(robot, "name", None) or getattr(getattr(robot, "__self__", None), "name", "robot")
    comments = [frame_comment(SIMULATED_FRAME),
                f"simulated robot: {robot_name}; inputs: valve digits; tip in mm",
                f"plan: {plan.kind} {plan.parameters}; seed {plan.seed}; dwell {plan.dwell_s:g} s"
                + (f"; file {plan.source}" if plan.source else ""),
                f"steady reading: mean of the last {settled_s:g} s; tracker noise sigma per axis "
                f"{noise_sigma_mm:g} mm per sample; seed {seed}"]
    return Dataset(inputs=plan.digits.astype(float), outputs=readings,
                   input_names=input_names(plan.n_channels), output_names=output_names(1),
                   extra=plan.tags(), integer_inputs=True, input_unit="digits", comments=comments,
                   column_order=(["step"] + input_names(plan.n_channels) + output_names(1)
                                 + ["pattern", "level", "visit"]))
