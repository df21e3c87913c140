"""A simulated tip tracker: the robot's true tip plus Gaussian measurement noise."""
import numpy as np
from scipy.special import erfinv


def sigma_for_fraction_within(half_width_mm, fraction=0.94):
    """Per-axis sigma (mm) such that ``fraction`` of Gaussian errors lie within +-half_width_mm.

    Thesis Fig. 4.2: 94% within 6 mm -> sigma = 6 / 1.8808 = 3.19 mm.
    """
    if not half_width_mm > 0:
        raise ValueError(f"half width must be positive, got {half_width_mm}")
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"fraction must be in (0, 1), got {fraction}")
    return float(half_width_mm) / (np.sqrt(2.0) * float(erfinv(fraction)))


class SimulatedTracker:
    """Measures a simulated robot's tip with per-axis Gaussian noise of ``noise_sigma`` mm."""

    def __init__(self, robot, noise_sigma=0.0, seed=None):
        sigma = np.broadcast_to(np.asarray(noise_sigma, dtype=float), (3,))
        if np.any(sigma < 0) or not np.all(np.isfinite(sigma)):
            raise ValueError(f"noise sigma must be finite and >= 0 mm, got {noise_sigma}")
        self.robot = robot
        self.noise_sigma = sigma.copy()
        self.seed = seed
        self._rng = np.random.default_rng(seed)

    def measure(self, U):
        """Measured tip positions (n, 3) in mm for inputs U (n, n_inputs)."""
        tip = self.robot.tip(U)
        return tip + self._rng.standard_normal(tip.shape) * self.noise_sigma
