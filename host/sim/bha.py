"""Bionic Handling Assistant reduced to one segment (thesis section 2.4), in millimetres."""
import numpy as np

from host.sim.constant_curvature import segment_tip

OFFSET_FRAMES = ("base", "end")


class BHASegment:
    """One BHA segment: inputs are three actuator lengths in mm (thesis: 0.1-0.3 m -> 100-300 mm).

    The first BHA segment radius (0.1 m) follows the CoR-Lab model. The thesis puts the end
    effector "with an offset of 0.148 m in z-direction from the last segment": read as the base
    frame's z direction (``offset_frame="base"``, the default) the offset is a constant shift; read
    as the segment end frame's z axis (``"end"``) it is a lever that turns with the bending. The
    thesis' figures fit the first reading: noise-free forward errors of order 1e-5 m at order 4
    (Fig. 4.1) and a 0.33 mm open-loop circle with one cubic (Fig. 4.4). Measured here on the
    20-level grid, one cluster: order 3 / order 4 forward error 0.32 / 0.038 mm with the base-frame
    offset, 0.95 / 0.13 mm with the end-frame lever.
    """

    n_inputs = 3
    input_names = ("u0", "u1", "u2")
    integer_inputs = False
    name = "bha"

    def __init__(self, segment_radius_mm=100.0, tip_offset_mm=148.0, offset_frame="base",
                 length_low_mm=100.0, length_high_mm=300.0):
        if offset_frame not in OFFSET_FRAMES:
            raise ValueError(f"offset_frame must be one of {', '.join(OFFSET_FRAMES)}, got {offset_frame!r}")
        self.segment_radius_mm = float(segment_radius_mm)
        self.tip_offset_mm = float(tip_offset_mm)
        self.offset_frame = offset_frame
        self.input_low = np.full(3, float(length_low_mm))
        self.input_high = np.full(3, float(length_high_mm))

    def tip(self, U):
        """Tip positions (n, 3) in mm for actuator lengths U (n, 3) in mm, clipped to the range."""
        U = np.clip(np.atleast_2d(np.asarray(U, dtype=float)), self.input_low, self.input_high)
        if self.offset_frame == "end":
            return segment_tip(U, self.segment_radius_mm, self.tip_offset_mm)
        return segment_tip(U, self.segment_radius_mm) + np.array([0.0, 0.0, self.tip_offset_mm])
