"""Local polynomial kinematics of a soft continuum robot (thesis section 2.2, Holsten et al.).

`LocalPolynomialKinematics` clusters the actuator space (k-means), fits per cluster a forward
polynomial of order `order`, an inverse polynomial of order `ik_order` and the order-1
pseudoinverse model, and learns a pruned Gini tree from shape vectors to clusters.

* forward (`predict`): the cluster of an actuator input is its nearest k-means centroid; that
  cluster's polynomial gives the shape vector, clamped to the cluster's output bounds (eq. 2.31;
  with ``output_clamp="extrapolation"`` only where the input lies outside the cluster's training
  input box, see `host.learn.local_model.LocalModel.forward`).
* inverse: the cluster is chosen by the tree (``select="tree"``) or by trying every cluster and
  keeping the one whose forward model lands closest to the target (``select="min"``).

Neighbourhood training (``neighbourhood=True``, see `host.learn.clustering`) was measured with
``python benchmarks/bench_fit.py --neighbourhood`` (simulated module, 14 cubic clusters, 5600
train / 2400 validation, errors in mm against the noiseless tip; 2026-12-14):

    ======================  ========  ==============  =============
    run                     forward   inverse (tree)  inverse (min)
    ======================  ========  ==============  =============
    seed 0, noise 0.5 mm    0.208     0.346           0.210
      neighbourhood         0.346     0.331           0.248
    seed 1, noise 0.5 mm    0.200     0.339           0.242
      neighbourhood         0.350     0.444           0.257
    seed 2, noise 0.5 mm    0.207     0.349           0.227
      neighbourhood         0.370     0.380           0.256
    seed 0, no noise        0.070     0.217           0.051
      neighbourhood         0.208     0.189           0.080
    ======================  ========  ==============  =============

It does not help here: the forward error is worse in every run (a ball of ~n_k + 2 sqrt(n_k)
nearest samples does not cover the corners of a k-means cell, which the forward model is then
asked to extrapolate), the min-selection inverse is worse in every run and the tree-selection
inverse is mixed. Hence the default ``neighbourhood=False``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from numbers import Integral

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_array, check_is_fitted

from .basis import MAX_INPUTS, MAX_ORDER, InputScaling, MonomialBasis, n_terms
from .clustering import ClusteringError, KMeansDraws, nearest_centroid
from .local_model import fit_local_model
from .tree import fit_tree

MAX_POINTS = 20
SELECTIONS = ("tree", "min")
OUTPUT_CLAMPS = ("bounds", "extrapolation")
IK_SOLVERS = ("batched", "slsqp")


def tip_errors(shapes_true: np.ndarray, shapes_pred: np.ndarray) -> np.ndarray:
    """Euclidean tip error per sample, mm, averaged over the P tracked points: shape (n,)."""
    diff = np.asarray(shapes_pred, dtype=float) - np.asarray(shapes_true, dtype=float)
    return np.linalg.norm(diff.reshape(len(diff), diff.shape[1] // 3, 3), axis=2).mean(axis=1)


class LocalPolynomialKinematics(BaseEstimator):
    """Forward and inverse kinematics from clustered local polynomials.

    Parameters
    ----------
    n_clusters : number of k-means clusters (local models).
    order : forward polynomial order d (1..14).
    ik_order : order of the polynomial the inverse minimises (1..14); None = `order`.
    select : cluster selection for the inverse, "tree" or "min".
    neighbourhood : train each local model on the samples nearest its centroid (overlapping).
    ik_solver : "batched" (vectorised projected Levenberg-Marquardt) or "slsqp" (per target).
    output_clamp : "bounds" clamps every forward prediction to the cluster's output bounds
        (eq. 2.31); "extrapolation" only those whose input lies outside the cluster's inputs.
    random_state : seed of the clustering draws and the tree.

    Fitted attributes: n_inputs_, n_points_, ik_order_, k_min_, input_min_, input_max_,
    centroids_ (K, N, scaled), clusters_ (list of LocalModel), tree_ (FlatTree), labels_.
    """

    def __init__(self, n_clusters=1, order=3, ik_order=None, select="tree", neighbourhood=False,
                 ik_solver="batched", output_clamp="bounds", random_state=None):
        self.n_clusters = n_clusters
        self.order = order
        self.ik_order = ik_order
        self.select = select
        self.neighbourhood = neighbourhood
        self.ik_solver = ik_solver
        self.output_clamp = output_clamp
        self.random_state = random_state

    # ----------------------------------------------------------------------------- validation
    def _validate_params(self):
        def integer(name, value, low, high):
            if isinstance(value, bool) or not isinstance(value, Integral) or not low <= value <= high:
                raise ValueError(f"{name} must be an integer in {low}..{high}, got {value!r}")

        integer("n_clusters", self.n_clusters, 1, 10_000)
        integer("order", self.order, 1, MAX_ORDER)
        if self.ik_order is not None:
            integer("ik_order", self.ik_order, 1, MAX_ORDER)
        if self.select not in SELECTIONS:
            raise ValueError(f"select must be one of {SELECTIONS}, got {self.select!r}")
        if self.ik_solver not in IK_SOLVERS:
            raise ValueError(f"ik_solver must be one of {IK_SOLVERS}, got {self.ik_solver!r}")
        if self.output_clamp not in OUTPUT_CLAMPS:
            raise ValueError(f"output_clamp must be one of {OUTPUT_CLAMPS}, got {self.output_clamp!r}")
        if not isinstance(self.neighbourhood, (bool, np.bool_)):
            raise ValueError(f"neighbourhood must be True or False, got {self.neighbourhood!r}")

    def _check_inputs(self, X):
        X = check_array(X, dtype=float, ensure_2d=True)
        if X.shape[1] != self.n_inputs_:
            raise ValueError(f"expected {self.n_inputs_} actuator inputs per row, got {X.shape[1]}")
        return X

    def _check_shapes(self, y):
        y = check_array(y, dtype=float, ensure_2d=True)
        if y.shape[1] != 3 * self.n_points_:
            raise ValueError(f"expected shape vectors of {3 * self.n_points_} values "
                             f"({self.n_points_} points), got {y.shape[1]}")
        return y

    # ---------------------------------------------------------------------------------- fit
    def fit(self, X, y):
        """Learn from actuator inputs X (n, N) and shape vectors y (n, 3P) in mm."""
        X, y, scaling = self._prepare(X, y)
        draws = KMeansDraws(scaling.scale(X), self.n_clusters, self._partition_seed())
        parts = draws.partition(self.k_min_, self._top_order(), bool(self.neighbourhood))
        tree = fit_tree(y, parts.labels, random_state=parts.seed)
        return self._fit_partitioned(X, y, scaling, parts, tree)

    def _prepare(self, X, y):
        """Validate parameters and data, set the data-shape attributes; (X, y, input scaling)."""
        self._validate_params()
        X = check_array(X, dtype=float, ensure_2d=True)
        y = check_array(y, dtype=float, ensure_2d=True)
        if len(X) != len(y):
            raise ValueError(f"X has {len(X)} rows but y has {len(y)}")
        if not 1 <= X.shape[1] <= MAX_INPUTS:
            raise ValueError(f"number of actuator inputs must be 1..{MAX_INPUTS}, got {X.shape[1]}")
        if y.shape[1] % 3 or not 1 <= y.shape[1] // 3 <= MAX_POINTS:
            raise ValueError(f"shape vectors must hold 3 coordinates for 1..{MAX_POINTS} points, "
                             f"got {y.shape[1]} values per row")
        self.n_inputs_ = self.n_features_in_ = X.shape[1]
        self.n_points_ = y.shape[1] // 3
        self.ik_order_ = self.order if self.ik_order is None else int(self.ik_order)
        self.k_min_ = n_terms(self.n_inputs_, self._top_order())
        scaling = InputScaling.from_data(X)
        self.input_min_, self.input_max_ = scaling.input_min, scaling.input_max
        return X, y, scaling

    def _top_order(self):
        """The higher of the forward and inverse orders: it sets k_min (eq. 2.41)."""
        return max(self.order, self.order if self.ik_order is None else int(self.ik_order))

    def _partition_seed(self):
        """Seed of the k-means draw sequence (see `host.learn.clustering.KMeansDraws`)."""
        return check_random_state(self.random_state).randint(np.iinfo(np.int32).max)

    def _fit_partitioned(self, X, y, scaling, parts, tree):
        """Fit the local models of an accepted partition; `tree` is the tree of its labels."""
        forward_basis, inverse_basis = self._bases()
        self.clusters_ = [fit_local_model(X[rows], y[rows], scaling, forward_basis, inverse_basis)
                          for rows in parts.members]
        self.centroids_ = parts.centroids
        self.labels_ = parts.labels
        self.tree_ = tree
        return self

    # ------------------------------------------------------------------------------ helpers
    def _bases(self):
        forward = MonomialBasis(self.n_inputs_, self.order)
        inverse = forward if self.ik_order_ == self.order else MonomialBasis(self.n_inputs_, self.ik_order_)
        return forward, inverse

    @property
    def scaling_(self) -> InputScaling:
        return InputScaling(self.input_min_, self.input_max_)

    # ---------------------------------------------------------------------------- forward
    def predict(self, X):
        """Forward kinematics: shape vectors (n, 3P) in mm, clamped (see `output_clamp`)."""
        check_is_fitted(self, "clusters_")
        X = self._check_inputs(X)
        x = self.scaling_.scale(X)
        labels = nearest_centroid(x, self.centroids_)
        forward_basis, _ = self._bases()
        shapes = np.empty((len(X), 3 * self.n_points_))
        for k, cluster in enumerate(self.clusters_):
            rows = labels == k
            if rows.any():
                shapes[rows] = cluster.forward(forward_basis, self.scaling_, x[rows],
                                               self.output_clamp)
        return shapes

    # ---------------------------------------------------------------------------- inverse
    def inverse(self, y, select=None, return_cluster=False):
        """Actuator inputs (n, N) that reach the shape vectors y (n, 3P); labels if asked."""
        check_is_fitted(self, "clusters_")
        select = self.select if select is None else select
        if select not in SELECTIONS:
            raise ValueError(f"select must be one of {SELECTIONS}, got {select!r}")
        y = self._check_shapes(y)
        forward_basis, inverse_basis = self._bases()
        scaling = self.scaling_
        inputs = np.empty((len(y), self.n_inputs_))
        if select == "tree":
            labels = self.tree_.predict(y)
            for k, cluster in enumerate(self.clusters_):
                rows = labels == k
                if rows.any():
                    inputs[rows] = cluster.inverse(inverse_basis, scaling, y[rows], self.ik_solver)
        else:
            best = np.full(len(y), np.inf)
            labels = np.zeros(len(y), dtype=np.int64)
            for k, cluster in enumerate(self.clusters_):
                candidate = cluster.inverse(inverse_basis, scaling, y, self.ik_solver)
                error = tip_errors(y, cluster.forward(forward_basis, scaling, scaling.scale(candidate),
                                                         self.output_clamp))
                better = error < best
                inputs[better], best[better], labels[better] = candidate[better], error[better], k
        return (inputs, labels) if return_cluster else inputs

    def score(self, X, y):
        """Minus the mean Euclidean tip error (mm, averaged over points): higher is better."""
        y = self._check_shapes(y) if hasattr(self, "n_points_") else y
        return -float(np.mean(tip_errors(y, self.predict(X))))

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.required = True
        tags.target_tags.multi_output = True
        return tags


@dataclass
class OrderFit:
    """One order of `fit_orders`: the fitted estimator, or why its clusters cannot be formed."""

    order: int
    estimator: LocalPolynomialKinematics | None
    error: ClusteringError | None
    fit_s: float  # what fitting this order alone costs: own models + its k-means draws + its tree


def fit_orders(X, y, orders, **params) -> list[OrderFit]:
    """Fit `LocalPolynomialKinematics(order=d, **params)` for every d in `orders`, sharing work.

    The k-means draws and the pruned tree do not depend on the order: every order takes the first
    draw of one seeded sequence whose clusters hold its k_min (eq. 2.41), so orders whose k_min a
    draw satisfies share it and its tree, and a higher order redraws only when a cluster is too
    small for it (still at most 30 draws, else its `ClusteringError`). Each estimator equals the
    one `fit` gives for that order alone with the same int (or None-drawn) `random_state`; the
    draw sequence's seed is taken once from `random_state`. Results come in ascending order.
    """
    if "order" in params:
        raise ValueError("fit_orders takes the orders as its `orders` argument, not as `order`")
    orders = sorted({int(d) for d in orders})
    draws, trees, tree_seconds, results = None, {}, {}, []
    for order in orders:
        start = time.perf_counter()
        estimator = LocalPolynomialKinematics(order=order, **params)
        X_, y_, scaling = estimator._prepare(X, y)
        if draws is None:
            draws = KMeansDraws(scaling.scale(X_), estimator.n_clusters, estimator._partition_seed())
        shared_before = sum(draws.seconds) + sum(tree_seconds.values())
        try:
            parts = draws.partition(estimator.k_min_, estimator._top_order(),
                                    bool(estimator.neighbourhood))
        except ClusteringError as exc:
            results.append(OrderFit(order, None, exc, time.perf_counter() - start))
            continue
        if parts.draw not in trees:
            tree_start = time.perf_counter()
            trees[parts.draw] = fit_tree(y_, parts.labels, random_state=parts.seed)
            tree_seconds[parts.draw] = time.perf_counter() - tree_start
        estimator._fit_partitioned(X_, y_, scaling, parts, trees[parts.draw])
        shared_now = sum(draws.seconds) + sum(tree_seconds.values()) - shared_before
        own = time.perf_counter() - start - shared_now
        shared = sum(draws.seconds[:parts.draw + 1]) + tree_seconds[parts.draw]
        results.append(OrderFit(order, estimator, None, own + shared))
    return results
