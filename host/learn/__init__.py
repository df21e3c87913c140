"""Learning core: clustered local polynomial kinematics (thesis ch. 2.2)."""

from .basis import InputScaling, MonomialBasis, coefficients, exponents, fit_weights, n_terms
from .clustering import ClusteringError, KMeansDraws, partition
from .estimator import LocalPolynomialKinematics, OrderFit, fit_orders, tip_errors
from .inverse import solve_batched, solve_slsqp
from .local_model import LocalModel, fit_local_model
from .tree import FlatTree, fit_tree

__all__ = [
    "ClusteringError", "FlatTree", "InputScaling", "KMeansDraws", "LocalModel",
    "LocalPolynomialKinematics", "MonomialBasis", "OrderFit", "coefficients", "exponents",
    "fit_local_model", "fit_orders", "fit_tree", "fit_weights", "n_terms", "partition",
    "solve_batched", "solve_slsqp", "tip_errors",
]
