import itertools

import numpy as np
import pytest

from host.sim import (BHASegment, PneumaticModule, SimulatedTracker, digit_span_to_pa, digits_to_bar,
                      digits_to_pa, make_robot, sigma_for_fraction_within)
from host.sim.constant_curvature import segment_tip


def test_straight_segment_tip_is_length_plus_offset():
    tip = BHASegment().tip([[200.0, 200.0, 200.0]])
    np.testing.assert_allclose(tip, [[0.0, 0.0, 348.0]], atol=1e-9)


def test_single_actuator_bend_matches_constant_curvature_arc():
    # l = (L+e, L, L): theta = 2e/(3b), arc length L + e/3, bends away from actuator 0 (phi = pi).
    L, e, b = 200.0, 60.0, 100.0
    tip = segment_tip(np.array([[L + e, L, L]]), b)[0]
    theta = 2 * e / (3 * b)
    arc = L + e / 3
    radius = arc / theta
    np.testing.assert_allclose(tip, [radius * (1 - np.cos(theta)), 0.0, radius * np.sin(theta)], atol=1e-9)


def test_bha_is_symmetric_under_actuator_rotation():
    robot = BHASegment()
    u = np.array([[150.0, 220.0, 280.0]])
    p = robot.tip(u)[0]
    q = robot.tip(u[:, [2, 0, 1]])[0]
    angle = np.arctan2(q[1], q[0]) - np.arctan2(p[1], p[0])
    assert np.isclose(np.hypot(*p[:2]), np.hypot(*q[:2]))
    assert np.isclose(abs(np.cos(angle)), 0.5, atol=1e-9)  # rotated by +-120 degrees
    assert np.isclose(p[2], q[2])


def test_bha_tip_offset_frames():
    bent = np.array([[260.0, 200.0, 200.0]])
    segment_end = segment_tip(bent, 100.0)
    np.testing.assert_allclose(BHASegment().tip(bent), segment_end + [0.0, 0.0, 148.0], atol=1e-9)
    lever = BHASegment(offset_frame="end").tip(bent) - segment_end
    assert np.linalg.norm(lever) == pytest.approx(148.0)
    assert lever[0, 2] < 148.0 - 1.0  # the lever turns with the bending
    with pytest.raises(ValueError, match="offset_frame must be one of base, end"):
        BHASegment(offset_frame="tip")


def test_bha_inputs_are_clipped_to_the_thesis_range():
    robot = BHASegment()
    np.testing.assert_allclose(robot.tip([[50.0, 400.0, 200.0]]), robot.tip([[100.0, 300.0, 200.0]]))


def test_eq_4_1_digits_to_pressure():
    assert digits_to_bar(0) == pytest.approx(-8.224e-5)
    assert digits_to_bar(82) == pytest.approx(0.00586 * 82 - 8.224e-5)
    assert digits_to_pa(100) == pytest.approx((0.586 - 8.224e-5) * 1e5)
    assert digit_span_to_pa(1.0) == pytest.approx(586.0)


def test_module_hangs_down_and_has_the_thesis_workspace_size():
    robot = PneumaticModule()
    grid = np.array(list(itertools.product(range(0, 83, 2), repeat=3)), dtype=float)
    tips = robot.tip(grid)
    assert np.all(tips[:, 2] < 0)
    extent = np.ptp(tips, axis=0)
    # thesis silicone module: about 25 x 25 x 13 cm
    assert 220 < extent[0] < 280 and 220 < extent[1] < 280 and 110 < extent[2] < 150
    np.testing.assert_allclose(robot.tip([[0, 0, 0]]), [[0, 0, -robot.rest_length_mm]], atol=1e-9)


def test_module_elongation_is_monotone_and_stiffening():
    robot = PneumaticModule()
    e = robot.elongation_mm(np.linspace(0, 0.5, 11))
    assert np.all(np.diff(e) > 0) and np.all(np.diff(e, 2) < 0)
    assert robot.integer_inputs and robot.n_inputs == 3


def test_sigma_for_94_percent_within_6_mm():
    sigma = sigma_for_fraction_within(6.0, 0.94)
    assert sigma == pytest.approx(6.0 / 1.8808, rel=1e-4)
    noise = SimulatedTracker(make_robot("module"), sigma, seed=1).measure(np.zeros((200000, 3)))
    noise -= [0, 0, -150.0]
    assert np.mean(np.abs(noise) < 6.0) == pytest.approx(0.94, abs=0.003)


def test_tracker_is_seeded_and_noise_free_at_zero_sigma():
    robot = BHASegment()
    U = np.full((5, 3), 200.0)
    a = SimulatedTracker(robot, 1.0, seed=3).measure(U)
    b = SimulatedTracker(robot, 1.0, seed=3).measure(U)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(SimulatedTracker(robot, 0.0, seed=3).measure(U), robot.tip(U))


@pytest.mark.parametrize("bad", [-1.0, np.nan])
def test_tracker_rejects_bad_sigma(bad):
    with pytest.raises(ValueError, match="noise sigma"):
        SimulatedTracker(BHASegment(), bad)


def test_bad_robot_and_fraction_messages():
    with pytest.raises(ValueError, match="unknown robot 'arm'"):
        make_robot("arm")
    with pytest.raises(ValueError, match="fraction must be in"):
        sigma_for_fraction_within(6.0, 1.5)
    with pytest.raises(ValueError, match="half width must be positive"):
        sigma_for_fraction_within(0.0)
