"""Constant-curvature segment driven by three parallel actuator lengths (Rolf & Steil toroidal model).

Vectorised rewrite of the single-segment geometry of the CoR-Lab BHA model: three length actuators
at 120 degrees on a circle of radius ``b`` define a bending angle ``theta``, a bending plane angle
``phi`` and a mean arc length; the segment end frame is a rotation plus a chord translation.
"""
import numpy as np


def _sinc_half(theta):
    """sin(theta/2) / (theta/2), equal to 1 at theta = 0 (straight segment)."""
    return np.sinc(theta / (2.0 * np.pi))


def segment_tip(lengths, radius, tip_offset=0.0):
    """Position of a point ``tip_offset`` along the end-frame z axis, for each row of lengths.

    lengths: (n, 3) actuator lengths, any unit; radius and tip_offset in the same unit.
    Returns (n, 3) in that unit, base frame with z along the unbent segment.
    """
    lengths = np.asarray(lengths, dtype=float)
    l0, l1, l2 = lengths[:, 0], lengths[:, 1], lengths[:, 2]
    g_sq = l0 * l0 + l1 * l1 + l2 * l2 - (l0 * l1 + l0 * l2 + l1 * l2)
    theta = 2.0 * np.sqrt(np.maximum(g_sq, 0.0)) / (3.0 * radius)
    phi = np.arctan2(np.sqrt(3.0) * (l2 - l1), l1 + l2 - 2.0 * l0)
    mean_length = lengths.mean(axis=1)

    chord = mean_length * _sinc_half(theta)
    s_half, c_half = np.sin(theta / 2.0), np.cos(theta / 2.0)
    c_phi, s_phi = np.cos(phi), np.sin(phi)
    s_th, c_th = np.sin(theta), np.cos(theta)
    # The segment bends away from the longest actuator: chord and end-frame z axis point to -phi.
    translation = np.stack([-chord * s_half * c_phi, -chord * s_half * s_phi, chord * c_half], axis=1)
    end_z_axis = np.stack([-c_phi * s_th, -s_phi * s_th, c_th], axis=1)
    return translation + tip_offset * end_z_axis
