"""Sampling plans: which actuator inputs to visit when collecting training data (thesis 4.1.1)."""
import itertools

import numpy as np


class PlanError(ValueError):
    """A sampling plan cannot be built from the given parameters."""


def _bounds(low, high):
    low = np.atleast_1d(np.asarray(low, dtype=float))
    high = np.atleast_1d(np.asarray(high, dtype=float))
    if low.shape != high.shape or low.ndim != 1 or low.size == 0:
        raise PlanError(f"input bounds must be two equal-length vectors, got {low.shape} and {high.shape}")
    if np.any(~np.isfinite(low)) or np.any(~np.isfinite(high)) or np.any(high <= low):
        raise PlanError(f"every input needs low < high, got low={low.tolist()} high={high.tolist()}")
    return low, high


def permutation_grid(low, high, levels, integer=False):
    """Every combination of ``levels`` equally spaced values per actuator, (levels**N, N).

    Thesis: 20 levels over 3 actuators -> 8000 samples. With ``integer`` the levels are rounded
    to whole digits and must stay distinct.
    """
    low, high = _bounds(low, high)
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 2:
        raise PlanError(f"levels must be an integer >= 2, got {levels!r}")
    axes = [np.linspace(lo, hi, int(levels)) for lo, hi in zip(low, high)]
    if integer:
        axes = [np.round(a) for a in axes]
        for i, a in enumerate(axes):
            if np.unique(a).size != a.size:
                raise PlanError(f"{levels} levels do not fit as distinct integers in input {i} "
                                f"range {low[i]:g}..{high[i]:g}")
    return np.array(list(itertools.product(*axes)), dtype=float)


def uniform_random(low, high, n_samples, integer=False, seed=None):
    """``n_samples`` inputs drawn uniformly in [low, high] per actuator, (n_samples, N).

    With ``integer`` the draws are whole digits, low..high inclusive.
    """
    low, high = _bounds(low, high)
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < 1:
        raise PlanError(f"number of samples must be an integer >= 1, got {n_samples!r}")
    rng = np.random.default_rng(seed)
    if integer:
        return rng.integers(np.ceil(low).astype(int), np.floor(high).astype(int) + 1,
                            size=(int(n_samples), low.size)).astype(float)
    return rng.uniform(low, high, size=(int(n_samples), low.size))
