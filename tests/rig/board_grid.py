"""The board-versus-host grid of issue 14, shared by its tests and benchmarks/bench_board_grid.py.

Two plants (the default simulated module, and the module with the calibrated hysteresis and
creep, its data taken in grid order), 4, 14 and 64 clusters, and (order, ik order) in (1,1),
(2,1), (2,2), (3,1), (3,2), (3,3); every model `--candidates 2 --refine --quantize` with 2
refinement iterations, trained on the 8000-step 20-level grid with 0.7 mm tracker noise. Targets:
the noise-free static tips of 2000 random whole-digit vectors within the limits (seed 0), graded
by the plant's noise-free static tip at the answered digits.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from host.board_model import BoardReference, build_image
from host.learn import LocalPolynomialKinematics

PLANTS = ("module", "module with hysteresis and creep")
CLUSTERS = (4, 14, 64)
ORDERS = ((1, 1), (2, 1), (2, 2), (3, 1), (3, 2), (3, 3))
CELLS = [(plant, k, order, ik) for plant in PLANTS for k in CLUSTERS for order, ik in ORDERS]
MAX_DIGIT = 82
TARGETS = 2000
NOISE_MM = 0.7


def cell_id(cell) -> str:
    plant, k, order, ik = cell
    return f"{'memory' if plant != PLANTS[0] else 'module'}-K{k}-order{order}-ik{ik}"


@lru_cache(maxsize=None)
def plant_data(plant: str):
    """(training inputs, readings, static tip function) of a plant."""
    from host.plans import grid_plan
    from host.sim import PneumaticModule, calibrated_memory_module
    from host.sim.acquisition import simulate_run
    plan = grid_plan([MAX_DIGIT] * 3, levels=20)
    if plant == PLANTS[0]:
        module = PneumaticModule()
        data = simulate_run(plan, module, noise_sigma_mm=NOISE_MM, seed=0)
        return data.inputs, data.outputs, module.tip
    robot = calibrated_memory_module()
    data = simulate_run(plan, robot, noise_sigma_mm=NOISE_MM, seed=0)
    return data.inputs, data.outputs, robot.static_tip


@lru_cache(maxsize=None)
def targets(plant: str):
    """(digits, noise-free static tips) of the grid's targets."""
    digits = np.random.default_rng(0).integers(0, MAX_DIGIT + 1, size=(TARGETS, 3)).astype(float)
    return digits, plant_data(plant)[2](digits)


@lru_cache(maxsize=None)
def model(cell):
    plant, k, order, ik = cell
    inputs, readings, _ = plant_data(plant)
    return LocalPolynomialKinematics(n_clusters=k, order=order, ik_order=ik, random_state=0,
                                     n_candidates=2, refine=True, quantize=True,
                                     refine_iterations=2).fit(inputs, readings)


@dataclass(frozen=True)
class CellResult:
    host_mean: float
    host_max: float
    board_mean: float
    board_max: float


def evaluate(cell) -> CellResult:
    """Host and board (its float32 reference) on the cell's targets, graded by the plant."""
    plant = cell[0]
    estimator = model(cell)
    _, tips = targets(plant)
    tip = plant_data(plant)[2]
    host = np.clip(estimator.inverse(tips), 0, MAX_DIGIT)
    board = BoardReference(build_image(estimator, bytes(16))).inverse(
        tips, np.full(3, MAX_DIGIT)).digits.astype(float)
    host_error = np.linalg.norm(tip(host) - tips, axis=1)
    board_error = np.linalg.norm(tip(board) - tips, axis=1)
    return CellResult(float(host_error.mean()), float(host_error.max()),
                      float(board_error.mean()), float(board_error.max()))
