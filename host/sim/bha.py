"""Bionic Handling Assistant reduced to one segment (thesis section 2.4), in millimetres."""
import numpy as np

from host.sim.constant_curvature import segment_tip


class BHASegment:
    """One BHA segment: inputs are three actuator lengths in mm (thesis: 0.1-0.3 m -> 100-300 mm).

    The first BHA segment radius (0.1 m) and the 0.148 m end-effector offset along the segment's
    end z axis follow the CoR-Lab model; the tip is returned in mm in the base frame.
    """

    n_inputs = 3
    input_names = ("u0", "u1", "u2")
    integer_inputs = False
    name = "bha"

    def __init__(self, segment_radius_mm=100.0, tip_offset_mm=148.0, length_low_mm=100.0,
                 length_high_mm=300.0):
        self.segment_radius_mm = float(segment_radius_mm)
        self.tip_offset_mm = float(tip_offset_mm)
        self.input_low = np.full(3, float(length_low_mm))
        self.input_high = np.full(3, float(length_high_mm))

    def tip(self, U):
        """Tip positions (n, 3) in mm for actuator lengths U (n, 3) in mm, clipped to the range."""
        U = np.clip(np.atleast_2d(np.asarray(U, dtype=float)), self.input_low, self.input_high)
        return segment_tip(U, self.segment_radius_mm, self.tip_offset_mm)
