"""Acceptance against the thesis on the simulated robots (section 4.1.1 Table 4.1, Figs 4.4-4.5;
section 4.2.3). Full-size figures with 10 splits are printed by benchmarks/bench_acceptance.py."""
import numpy as np
import pytest

from host.learn import LocalPolynomialKinematics
from host.pipeline import demo_targets, drive_open_loop
from host.plans import permutation_grid, uniform_random
from host.sim import BHASegment, PneumaticModule, SimulatedTracker, sigma_for_fraction_within
from host.study import mean_euclidean, run_study, split_indices
from host.trajectory import circle

THESIS_SIGMA = sigma_for_fraction_within(6.0, 0.94)  # Fig. 4.2: 94% within 6 mm
# Mid-height of the one-segment workspace (tip z from about 250 to 450 mm), inside its limits.
BHA_CIRCLE = dict(centre=(0.0, 0.0, 350.0), radius=60.0)


@pytest.fixture(scope="module")
def bha():
    return BHASegment()


@pytest.fixture(scope="module")
def bha_grid(bha):
    return permutation_grid(bha.input_low, bha.input_high, 20)


def test_noise_free_bha_one_cluster_order_4_is_far_below_a_millimetre(bha, bha_grid):
    S = bha.tip(bha_grid)
    train, val = split_indices(len(S), 0.7, 0, seed=0)
    errors = {}
    for order in (4, 6):
        est = LocalPolynomialKinematics(n_clusters=1, order=order).fit(bha_grid[train], S[train])
        errors[order] = mean_euclidean(est.predict(bha_grid[val]), S[val])
    assert errors[4] < 0.05   # measured 0.038 mm: the toroidal geometry is nearly polynomial
    assert errors[6] < 0.005


def test_noisy_bha_study_best_forward_error_matches_thesis_table_4_1(bha, bha_grid):
    S = SimulatedTracker(bha, THESIS_SIGMA, seed=0).measure(bha_grid)
    result = run_study(bha_grid, S, [1, 2], [3, 4], n_splits=3, seed=0, n_jobs=1, progress=False)
    best = min(e["fwd_val_mm_mean"] for e in result.summary)
    assert best == pytest.approx(4.8, rel=0.10)
    # The error is measured against noisy targets: the noise alone contributes E|n| of a 3-D
    # Gaussian, sigma*sqrt(8/pi) = 5.09 mm; the model error adds almost nothing on top.
    noise_floor = THESIS_SIGMA * np.sqrt(8 / np.pi)
    assert noise_floor <= best < 1.02 * noise_floor


# Bounds: the thesis' circles (Fig. 4.4, random data): 0.33 mm with one cubic, 1.2 mm with two.
@pytest.mark.parametrize("clusters, order, bound", [(1, 3, 0.33), (2, 3, 1.2)])
def test_open_loop_circle_through_noise_free_bha(bha, clusters, order, bound):
    U = uniform_random(bha.input_low, bha.input_high, 8000, seed=0)  # thesis Fig. 4.4: random data
    S = SimulatedTracker(bha, THESIS_SIGMA, seed=0).measure(U)
    train, _ = split_indices(len(U), 0.7, 0, seed=0)
    est = LocalPolynomialKinematics(n_clusters=clusters, order=order, random_state=0).fit(U[train], S[train])
    targets = circle(BHA_CIRCLE["centre"], BHA_CIRCLE["radius"])
    reached = bha.tip(est.inverse(targets))
    assert mean_euclidean(reached, targets) <= bound


def test_module_open_loop_circle_and_figure_8_within_3_mm():
    robot = PneumaticModule()
    U = permutation_grid(robot.input_low, robot.input_high, 20, integer=True)
    S = SimulatedTracker(robot, 0.7, seed=0).measure(U)
    result = run_study(U, S, [1, 2], [3, 4], n_splits=2, seed=0, n_jobs=1, progress=False)
    pick = result.pick
    train, _ = split_indices(len(U), 0.7, 0, seed=0)
    est = LocalPolynomialKinematics(n_clusters=pick["clusters"], order=pick["order"],
                                    random_state=0).fit(U[train], S[train])
    for name in ("circle", "lemniscate"):
        _, _, err = drive_open_loop(est, robot, demo_targets(name))
        assert err.mean() <= 3.0, name
