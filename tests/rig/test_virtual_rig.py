"""The simulated rig: trajectories played on the virtual Due drive the simulated module."""
import numpy as np
import pytest

from host.rig import rig_pb2
from host.rig.dac_tap import Latch
from host.sim import PneumaticModule
from host.trajectory import circle
from host.virtual_rig import held_codes, play_on_virtual_due

CIRCLE = dict(centre=(0.0, 0.0, -185.0), radius=40.0, rotation_x_deg=10.0)


def test_board_circle_moves_the_simulated_module_onto_the_targets(virtual_due_binary):
    run = play_on_virtual_due(PneumaticModule(), "circle", spacing=4.0, binary=virtual_due_binary,
                              **CIRCLE)
    # the board generated the same points as the host (eq. 4.4)
    np.testing.assert_allclose(run.targets, circle(spacing=4.0, **CIRCLE), atol=1e-3)
    assert len(run.model_id) == 32 and set(np.unique(run.clusters)) <= set(range(14))
    assert np.all((run.digits >= 0) & (run.digits <= 82))  # within the board's default limit
    # the committed default model is order 1 (affine per cluster): measured 2.53 +- 0.77 mm
    assert run.errors.mean() < 3.5 and run.errors.max() < 8.0


def _point(digits):
    point = rig_pb2.PointReached()
    point.digits.extend(digits)
    return point


def test_latches_pair_with_points_in_order_and_must_agree_with_the_reports():
    latches = [Latch(10, (5, 6, 7, 0, 0, 0, 0, 0), 0.0), Latch(20, (8, 9, 10, 0, 0, 0, 0, 0), 0.0),
               Latch(30, (0,) * 8, 0.0)]  # the vent after the last dwell
    held = held_codes(latches, [_point([5, 6, 7]), _point([8, 9, 10])], 3)
    np.testing.assert_array_equal(held, [[5, 6, 7], [8, 9, 10]])
    with pytest.raises(RuntimeError, match=r"point 1: the DAC latched \[8, 9, 10\] but the board "
                                           r"reported \[8, 9, 11\]"):
        held_codes(latches, [_point([5, 6, 7]), _point([8, 9, 11])], 3)
    with pytest.raises(RuntimeError, match="3 points commanded but only 2 DAC latches seen"):
        held_codes(latches[:2], [_point([5, 6, 7])] * 3, 3)
