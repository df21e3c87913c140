"""Point-to-point trajectories of thesis eq. (4.3)-(4.5), in mm.

The board generates the same points; the counts and spacing rules are the project's shared
convention (spacing s, default 4 mm; round half away from zero).
"""
import numpy as np

LEMNISCATE_LENGTH_PER_RADIUS = 5.24411510858424


class TrajectoryError(ValueError):
    """A trajectory cannot be built from the given parameters."""


def _round_half_away(x):
    return int(np.sign(x) * np.floor(abs(x) + 0.5))


def _vector3(value, name):
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise TrajectoryError(f"{name} must be three finite numbers (mm), got {value!r}")
    return v


def _positive(value, name):
    if not (np.isfinite(value) and value > 0):
        raise TrajectoryError(f"{name} must be a positive number of mm, got {value!r}")
    return float(value)


def rotation_x(angle_deg):
    """Rotation matrix T about the x axis by ``angle_deg`` degrees."""
    phi = np.deg2rad(angle_deg)
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def line(start, direction, spacing=4.0):
    """Eq. (4.3): p(t) = start + t * direction, n = max(1, round(|direction|/s)) segments, n+1 points."""
    p0 = _vector3(start, "start")
    d = _vector3(direction, "direction")
    s = _positive(spacing, "spacing")
    n = max(1, _round_half_away(np.linalg.norm(d) / s))
    t = np.arange(n + 1) / n
    return p0 + t[:, None] * d


def _planar_curve(x, y, centre, rotation_x_deg):
    planar = np.stack([x, y, np.zeros_like(x)], axis=1)
    return planar @ rotation_x(rotation_x_deg).T + centre


def circle(centre, radius, rotation_x_deg=0.0, spacing=4.0):
    """Eq. (4.4): n = max(3, round(2 pi r / s)) points, theta_k = 2 pi k / n, end not repeated."""
    c = _vector3(centre, "centre")
    r = _positive(radius, "radius")
    s = _positive(spacing, "spacing")
    n = max(3, _round_half_away(2.0 * np.pi * r / s))
    theta = 2.0 * np.pi * np.arange(n) / n
    return _planar_curve(r * np.cos(theta), r * np.sin(theta), c, rotation_x_deg)


def lemniscate(centre, radius, rotation_x_deg=0.0, spacing=4.0):
    """Eq. (4.5), Bernoulli figure-8: n = max(4, round(5.24411510858424 r / s)) points."""
    c = _vector3(centre, "centre")
    r = _positive(radius, "radius")
    s = _positive(spacing, "spacing")
    n = max(4, _round_half_away(LEMNISCATE_LENGTH_PER_RADIUS * r / s))
    theta = 2.0 * np.pi * np.arange(n) / n
    denom = 1.0 + np.sin(theta) ** 2
    return _planar_curve(r * np.cos(theta) / denom, r * np.sin(theta) * np.cos(theta) / denom,
                         c, rotation_x_deg)


TRAJECTORIES = {"line": line, "circle": circle, "lemniscate": lemniscate}
