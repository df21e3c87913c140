"""Point-to-point trajectories of thesis eq. (4.3)-(4.5), in mm.

The board generates the same points; the counts and spacing rules are the project's shared
convention (spacing s, default 4 mm; round half away from zero), and so is the limit: the board
refuses a trajectory of more than MAX_POINTS points (proto/README.md), and so does the host,
before allocating anything.
"""
import numpy as np

from host.firmware_constants import DEFAULT_SPACING_MM, LEMNISCATE_LENGTH_PER_RADIUS
from host.firmware_constants import MAX_GENERATED_POINTS as MAX_POINTS


class TrajectoryError(ValueError):
    """A trajectory cannot be built from the given parameters; `parameter` names the one."""

    def __init__(self, message, parameter=None):
        super().__init__(message)
        self.parameter = parameter


def _round_half_away(x):
    return int(np.sign(x) * np.floor(abs(x) + 0.5))


def _vector3(value, name):
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = None
    if v is None or v.shape != (3,) or not np.all(np.isfinite(v)):
        raise TrajectoryError(f"{name} must be three finite numbers (mm), got {value!r}", name)
    return v


def _positive(value, name):
    if not (np.isfinite(value) and value > 0):
        raise TrajectoryError(f"{name} must be a positive number of mm, got {value!r}", name)
    return float(value)


def _angle(value, name):
    if not np.isfinite(value):
        raise TrajectoryError(f"{name} must be a finite number of degrees, got {value!r}", name)
    return float(value)


def _count(segments_exact, minimum, spacing, extra=0):
    """max(minimum, round(segments_exact)), refused before anything is allocated when the
    trajectory would hold more than MAX_POINTS points (`extra`: the line's end point)."""
    if segments_exact <= MAX_POINTS:  # false for an overflow to inf: int() stays small
        count = max(minimum, _round_half_away(segments_exact))
        if count + extra <= MAX_POINTS:
            return count
    total = segments_exact + extra
    count_text = f"{total:.0f}" if total < 1e9 else f"{total:.4g}"
    raise TrajectoryError(f"spacing {spacing:g} mm gives {count_text} points, more than the "
                          f"{MAX_POINTS} a trajectory may hold (the board's limit); use a larger "
                          "spacing", "spacing")


def rotation_x(angle_deg):
    """Rotation matrix T about the x axis by ``angle_deg`` degrees."""
    phi = np.deg2rad(angle_deg)
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def line(start, direction, spacing=DEFAULT_SPACING_MM):
    """Eq. (4.3): p(t) = start + t * direction, n = max(1, round(|direction|/s)) segments, n+1 points."""
    p0 = _vector3(start, "start")
    d = _vector3(direction, "direction")
    s = _positive(spacing, "spacing")
    length = np.linalg.norm(d)
    if length == 0:
        raise TrajectoryError("direction must not be zero: the line would be one point repeated",
                              "direction")
    n = _count(length / s, 1, s, extra=1)
    t = np.arange(n + 1) / n
    return p0 + t[:, None] * d


def _planar_curve(x, y, centre, rotation_x_deg):
    planar = np.stack([x, y, np.zeros_like(x)], axis=1)
    return planar @ rotation_x(rotation_x_deg).T + centre


def circle(centre, radius, rotation_x_deg=0.0, spacing=DEFAULT_SPACING_MM):
    """Eq. (4.4): n = max(3, round(2 pi r / s)) points, theta_k = 2 pi k / n, end not repeated."""
    c = _vector3(centre, "centre")
    r = _positive(radius, "radius")
    s = _positive(spacing, "spacing")
    _angle(rotation_x_deg, "rotation_x_deg")
    n = _count(2.0 * np.pi * r / s, 3, s)
    theta = 2.0 * np.pi * np.arange(n) / n
    return _planar_curve(r * np.cos(theta), r * np.sin(theta), c, rotation_x_deg)


def lemniscate(centre, radius, rotation_x_deg=0.0, spacing=DEFAULT_SPACING_MM):
    """Eq. (4.5), Bernoulli figure-8: n = max(4, round(5.24411510858424 r / s)) points."""
    c = _vector3(centre, "centre")
    r = _positive(radius, "radius")
    s = _positive(spacing, "spacing")
    _angle(rotation_x_deg, "rotation_x_deg")
    n = _count(LEMNISCATE_LENGTH_PER_RADIUS * r / s, 4, s)
    theta = 2.0 * np.pi * np.arange(n) / n
    denom = 1.0 + np.sin(theta) ** 2
    return _planar_curve(r * np.cos(theta) / denom, r * np.sin(theta) * np.cos(theta) / denom,
                         c, rotation_x_deg)


TRAJECTORIES = {"line": line, "circle": circle, "lemniscate": lemniscate}
