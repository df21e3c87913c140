"""Local polynomial kinematics of a soft continuum robot (thesis section 2.2, Holsten et al.).

`LocalPolynomialKinematics` clusters the actuator space (k-means), fits per cluster a forward
polynomial of order `order`, an inverse polynomial of order `ik_order` and the order-1
pseudoinverse model, and learns a pruned Gini tree from shape vectors to clusters.

* forward (`predict`): the cluster of an actuator input is its nearest k-means centroid; that
  cluster's polynomial, clamped to its output bounds, gives the shape vector.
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

from numbers import Integral

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_array, check_is_fitted

from .basis import MAX_INPUTS, MAX_ORDER, InputScaling, MonomialBasis, n_terms
from .clustering import nearest_centroid, partition
from .local_model import fit_local_model
from .tree import fit_tree

MAX_POINTS = 20
SELECTIONS = ("tree", "min")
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
    random_state : seed of the clustering draws and the tree.

    Fitted attributes: n_inputs_, n_points_, ik_order_, k_min_, input_min_, input_max_,
    centroids_ (K, N, scaled), clusters_ (list of LocalModel), tree_ (FlatTree), labels_.
    """

    def __init__(self, n_clusters=1, order=3, ik_order=None, select="tree", neighbourhood=False,
                 ik_solver="batched", random_state=None):
        self.n_clusters = n_clusters
        self.order = order
        self.ik_order = ik_order
        self.select = select
        self.neighbourhood = neighbourhood
        self.ik_solver = ik_solver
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
        top_order = max(self.order, self.ik_order_)
        self.k_min_ = n_terms(self.n_inputs_, top_order)
        scaling = InputScaling.from_data(X)
        self.input_min_, self.input_max_ = scaling.input_min, scaling.input_max
        rng = check_random_state(self.random_state)
        parts = partition(scaling.scale(X), self.n_clusters, self.k_min_, top_order,
                          neighbourhood=bool(self.neighbourhood),
                          random_state=rng.randint(np.iinfo(np.int32).max))
        forward_basis, inverse_basis = self._bases()
        self.clusters_ = [fit_local_model(X[rows], y[rows], scaling, forward_basis, inverse_basis)
                          for rows in parts.members]
        self.centroids_ = parts.centroids
        self.labels_ = parts.labels
        self.tree_ = fit_tree(y, parts.labels, random_state=parts.seed)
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
        """Forward kinematics: shape vectors (n, 3P) in mm, clamped to the cluster bounds."""
        check_is_fitted(self, "clusters_")
        X = self._check_inputs(X)
        x = self.scaling_.scale(X)
        labels = nearest_centroid(x, self.centroids_)
        forward_basis, _ = self._bases()
        shapes = np.empty((len(X), 3 * self.n_points_))
        for k, cluster in enumerate(self.clusters_):
            rows = labels == k
            if rows.any():
                shapes[rows] = cluster.forward(forward_basis, x[rows])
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
                error = tip_errors(y, cluster.forward(forward_basis, scaling.scale(candidate)))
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
