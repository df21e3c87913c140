"""Inverse of a local polynomial model: eq. 2.36 minimised within the cluster's input box.

Two solvers, both in scaled input units and both started from the clamped order-1
pseudoinverse answer (eq. 2.37):

* `solve_batched`: projected Levenberg-Marquardt over all targets at once. Every target has its
  own damping; variables sitting on a bound with the gradient pointing outwards are frozen for the
  step (projected Newton), the step is projected onto the box and accepted only when it lowers
  that target's residual. Targets leave the iteration as they converge, so the cost is a few dozen
  vectorised numpy passes instead of thousands of Python-level optimiser calls.
* `solve_slsqp`: the thesis' reference, one scipy SLSQP call (bounds, analytic Jacobian) per
  target. Kept for comparison (benchmarks/bench_inverse.py) and as `ik_solver="slsqp"`.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from .basis import MonomialBasis


def _residual_and_jacobian(basis: MonomialBasis, weights, x, targets):
    values, basis_jac = basis.jacobian(x)
    residual = values @ weights - targets  # (m, M)
    jac = np.matmul(basis_jac.transpose(0, 2, 1), weights).transpose(0, 2, 1)  # (m, M, N)
    return residual, jac


def _cost(basis, weights, x, targets):
    residual = basis(x) @ weights - targets
    return np.einsum("km,km->k", residual, residual)


def solve_batched(basis: MonomialBasis, weights: np.ndarray, targets: np.ndarray,
                  x0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                  max_iter: int = 60, rtol: float = 1e-12) -> np.ndarray:
    """argmin_x ||basis(x) @ weights - target||^2 subject to lower <= x <= upper, per row.

    targets (m, M), x0 (m, N), lower/upper (N,) in scaled units. Returns x (m, N).
    """
    lower = np.broadcast_to(np.asarray(lower, dtype=float), x0.shape)
    upper = np.broadcast_to(np.asarray(upper, dtype=float), x0.shape)
    x = np.clip(np.array(x0, dtype=float), lower, upper)
    m, n_inputs = x.shape
    cost = _cost(basis, weights, x, targets)
    damping = np.full(m, 1e-3)
    active = np.arange(m)
    eye = np.eye(n_inputs)
    for _ in range(max_iter):
        if active.size == 0:
            break
        xa, lo, hi, ta = x[active], lower[active], upper[active], targets[active]
        residual, jac = _residual_and_jacobian(basis, weights, xa, ta)
        gradient = np.einsum("kmi,km->ki", jac, residual)
        hessian = np.einsum("kmi,kmj->kij", jac, jac)
        frozen = ((xa <= lo) & (gradient > 0)) | ((xa >= hi) & (gradient < 0))
        free = (~frozen).astype(float)
        diagonal = np.einsum("kii->ki", hessian)
        system = hessian * free[:, :, None] * free[:, None, :]
        system += eye * (damping[active, None] * (diagonal + 1e-12) * free + (1.0 - free))[:, None, :]
        step = np.linalg.solve(system, (-gradient * free)[..., None])[..., 0]
        trial = np.clip(xa + step, lo, hi)
        trial_cost = _cost(basis, weights, trial, ta)
        improved = trial_cost < cost[active]
        gain = cost[active] - trial_cost
        x[active[improved]] = trial[improved]
        old_cost = cost[active]
        cost[active[improved]] = trial_cost[improved]
        damping[active] = np.where(improved, damping[active] * 0.3, damping[active] * 10.0)
        projected_gradient = np.abs(gradient * free).max(axis=1)
        converged = ((improved & (gain <= rtol * old_cost))
                     | (cost[active] <= 1e-24)
                     | (projected_gradient <= 1e-14)
                     | (damping[active] > 1e12))
        active = active[~converged]
    return x


def solve_slsqp(basis: MonomialBasis, weights: np.ndarray, targets: np.ndarray,
                x0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                max_iter: int = 200, ftol: float = 1e-12) -> np.ndarray:
    """Same problem as `solve_batched`, one scipy SLSQP run per target (reference solver)."""
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    bounds = list(zip(lower, upper))
    x = np.clip(np.array(x0, dtype=float), lower, upper)
    for row, target in enumerate(targets):
        target = target[None, :]

        def objective(point):
            residual, jac = _residual_and_jacobian(basis, weights, point[None, :], target)
            return float(residual[0] @ residual[0]), 2.0 * (residual[0] @ jac[0])

        result = minimize(objective, x[row], jac=True, method="SLSQP", bounds=bounds,
                          options={"maxiter": max_iter, "ftol": ftol})
        x[row] = np.clip(result.x, lower, upper)
    return x
