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
from sklearn.utils.validation import check_array, check_is_fitted, validate_data

from host.firmware_constants import MAX_REFINE_ITERATIONS  # the board's bound

from .basis import InputScaling, MonomialBasis, n_terms
from .clustering import ClusteringError, KMeansDraws, nearest_centroid
from .limits import MAX_CLUSTERS, MAX_INPUTS, MAX_ORDER, MAX_POINTS
from .local_model import LocalModel, fit_local_model
from .serial import FormatError, Stored, value_from_json, value_to_json
from .tree import CANDIDATE_SLOTS, FlatTree, fit_tree

SELECTIONS = ("tree", "min")
QUANTIZE_MAX_VARIED = 8  # 2^8 = 256 floor/ceiling combinations at most per target
MAX_QUANTIZE_COMBINATIONS = 1 << QUANTIZE_MAX_VARIED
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
    n_candidates : clusters tried per target with select="tree": the tree's leaf lists its
        classes by training count, then the clusters nearest it (1: the tree's class only, as
        the thesis). Each candidate's inverse is scored by the forward model; the best wins.
    refine : after the inverse on the ik_order polynomial, refine it on the forward polynomial
        (order) within the cluster's box (changes nothing when ik_order equals order).
    quantize : integer inputs (valve digits, motor steps): the best of the 2^N floor / ceiling
        neighbours of the continuous inverse under the forward model, instead of rounding
        (at most MAX_QUANTIZE_COMBINATIONS of them: beyond, only the inputs whose fraction is
        nearest a half vary).
    refine_iterations : Levenberg-Marquardt iterations the board runs per candidate on its
        refinement polynomial of order 2 or 3 (an order-1 one needs none; the host's own inverse
        iterates to convergence); saved with the model, so the board's configuration is part of
        the model's id.

    Fitted attributes: n_inputs_ (= n_features_in_), n_points_, ik_order_, k_min_, scaling_
    (InputScaling), centroids_ (K, N, scaled), clusters_ (list of LocalModel), tree_ (FlatTree),
    labels_ (training labels; None on a model read by `from_dict`).

    `to_dict` / `from_dict` give the whole fitted model as plain JSON-ready data: every
    constructor parameter (from `get_params`) and the fitted parts, each of which stores its own
    fields (`host.learn.serial`); `host.model_file` wraps it in the versioned file.
    """

    def __init__(self, n_clusters=1, order=3, ik_order=None, select="tree", neighbourhood=False,
                 ik_solver="batched", output_clamp="bounds", random_state=None, n_candidates=1,
                 refine=False, quantize=False, refine_iterations=2):
        self.n_clusters = n_clusters
        self.order = order
        self.ik_order = ik_order
        self.select = select
        self.neighbourhood = neighbourhood
        self.ik_solver = ik_solver
        self.output_clamp = output_clamp
        self.random_state = random_state
        self.n_candidates = n_candidates
        self.refine = refine
        self.quantize = quantize
        self.refine_iterations = refine_iterations

    # ----------------------------------------------------------------------------- validation
    def _validate_params(self):
        def integer(name, value, low, high):
            if isinstance(value, bool) or not isinstance(value, Integral) or not low <= value <= high:
                raise ValueError(f"{name} must be an integer in {low}..{high}, got {value!r}")

        integer("n_clusters", self.n_clusters, 1, MAX_CLUSTERS)
        integer("order", self.order, 1, MAX_ORDER)
        if self.ik_order is not None:
            integer("ik_order", self.ik_order, 1, MAX_ORDER)
        if self.select not in SELECTIONS:
            raise ValueError(f"select must be one of {SELECTIONS}, got {self.select!r}")
        if self.ik_solver not in IK_SOLVERS:
            raise ValueError(f"ik_solver must be one of {IK_SOLVERS}, got {self.ik_solver!r}")
        if self.output_clamp not in OUTPUT_CLAMPS:
            raise ValueError(f"output_clamp must be one of {OUTPUT_CLAMPS}, got {self.output_clamp!r}")
        for name in ("neighbourhood", "refine", "quantize"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        integer("n_candidates", self.n_candidates, 1, CANDIDATE_SLOTS)
        integer("refine_iterations", self.refine_iterations, 0, MAX_REFINE_ITERATIONS)

    def _check_inputs(self, X):
        """Inputs of a fitted model: finite floats, as many columns (and names) as at fit."""
        return validate_data(self, X, reset=False, dtype=float)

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
        X, y = validate_data(self, X, y, dtype=float, multi_output=True, y_numeric=True,
                             ensure_min_samples=2)
        if y.ndim != 2:
            raise ValueError("y must be 2-D: one shape vector (x, y, z per tracked point) per row")
        if not 1 <= X.shape[1] <= MAX_INPUTS:
            raise ValueError(f"number of actuator inputs must be 1..{MAX_INPUTS}, got {X.shape[1]}")
        if y.shape[1] % 3 or not 1 <= y.shape[1] // 3 <= MAX_POINTS:
            raise ValueError(f"shape vectors must hold 3 coordinates for 1..{MAX_POINTS} points, "
                             f"got {y.shape[1]} values per row")
        self._set_shape(X.shape[1], y.shape[1] // 3)
        self.scaling_ = InputScaling.from_data(X)
        return X, y, self.scaling_

    def _set_shape(self, n_inputs, n_points):
        self.n_inputs_ = self.n_features_in_ = int(n_inputs)
        self.n_points_ = int(n_points)
        self.ik_order_ = self.order if self.ik_order is None else int(self.ik_order)
        self.k_min_ = n_terms(self.n_inputs_, self._top_order())

    def min_samples(self, n_inputs):
        """Fewest training samples `fit` can split into `n_clusters` clusters that each hold
        k_min (eq. 2.41) for `n_inputs` actuators; fewer always fail with a ClusteringError."""
        self._validate_params()
        k_min = n_terms(int(n_inputs), self._top_order())
        if self.neighbourhood:  # every model trains on its k_min nearest samples, shared
            return max(k_min, self.n_clusters)
        return self.n_clusters * k_min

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

    # ---------------------------------------------------------------------------- forward
    def predict(self, X, return_clamped=False):
        """Forward kinematics: shape vectors (n, 3P) in mm, clamped (see `output_clamp`).

        With ``return_clamped`` also a bool per row: the clamp changed that prediction (the
        input asks the model beyond the tips it was trained on)."""
        check_is_fitted(self, "clusters_")
        X = self._check_inputs(X)
        x = self.scaling_.scale(X)
        labels = nearest_centroid(x, self.centroids_)
        forward_basis, _ = self._bases()
        shapes = np.empty((len(X), 3 * self.n_points_))
        clamped = np.zeros(len(X), dtype=bool)
        for k, cluster in enumerate(self.clusters_):
            rows = labels == k
            if rows.any():
                shapes[rows], clamped[rows] = cluster.forward(
                    forward_basis, self.scaling_, x[rows], self.output_clamp, return_clamped=True)
        return (shapes, clamped) if return_clamped else shapes

    # ---------------------------------------------------------------------------- inverse
    def inverse(self, y, select=None, return_cluster=False, n_candidates=None, refine=None,
                quantize=None):
        """Actuator inputs (n, N) that reach the shape vectors y (n, 3P); labels if asked.

        select, n_candidates, refine and quantize default to the estimator's parameters."""
        check_is_fitted(self, "clusters_")
        select = self.select if select is None else select
        if select not in SELECTIONS:
            raise ValueError(f"select must be one of {SELECTIONS}, got {select!r}")
        n_candidates = self.n_candidates if n_candidates is None else int(n_candidates)
        refine = self.refine if refine is None else bool(refine)
        quantize = self.quantize if quantize is None else bool(quantize)
        y = self._check_shapes(y)
        forward_basis, inverse_basis = self._bases()
        scaling = self.scaling_
        if select == "tree" and n_candidates == 1:
            labels = self.tree_.predict(y)
            inputs = np.empty((len(y), self.n_inputs_))
            for k, cluster in enumerate(self.clusters_):
                rows = labels == k
                if rows.any():
                    inputs[rows] = cluster.inverse(inverse_basis, scaling, y[rows], self.ik_solver)
        else:
            if select == "tree":
                candidates = self._leaf_candidates(y, n_candidates)
            else:
                candidates = np.broadcast_to(np.arange(len(self.clusters_)), (len(y), len(self.clusters_)))
            inputs, labels = self._best_candidate(y, candidates, forward_basis, inverse_basis)
        if refine and self.ik_order_ != self.order:
            for k, cluster in enumerate(self.clusters_):
                rows = labels == k
                if rows.any():
                    inputs[rows] = cluster.inverse(forward_basis, scaling, y[rows], self.ik_solver,
                                                   start=inputs[rows], weights=cluster.forward_weights)
        if quantize:
            inputs = self._quantize(y, inputs, labels, forward_basis)
        return (inputs, labels) if return_cluster else inputs

    def _leaf_candidates(self, y, n_candidates):
        """(n, n_candidates) clusters to try per target from its tree leaf, -1 padded."""
        leaf = self.tree_.leaf_node(y)
        if self.tree_.leaf_candidates is None:  # a model saved before the tree kept them
            return self.tree_.leaf_class[leaf][:, None]
        return self.tree_.leaf_candidates[leaf, :n_candidates]

    def _best_candidate(self, y, candidates, forward_basis, inverse_basis):
        """Each target's inverse in each of its candidate clusters, scored by the forward model
        (output clamp included): the best, and its cluster."""
        scaling = self.scaling_
        best = np.full(len(y), np.inf)
        inputs = np.zeros((len(y), self.n_inputs_))
        labels = candidates[:, 0].astype(np.int64).copy()
        for slot in range(candidates.shape[1]):
            for k, cluster in enumerate(self.clusters_):
                rows = np.flatnonzero(candidates[:, slot] == k)
                if not rows.size:
                    continue
                candidate = cluster.inverse(inverse_basis, scaling, y[rows], self.ik_solver)
                # scored by the forward model as `predict` evaluates it: the cluster whose
                # centroid is nearest the candidate's inputs, which is not this cluster where its
                # inverse left its own region (its polynomial extrapolates there)
                error = tip_errors(y[rows], self.predict(candidate))
                better = error < best[rows]
                inputs[rows[better]], best[rows[better]], labels[rows[better]] = \
                    candidate[better], error[better], k
        return inputs, labels

    def _quantize(self, y, inputs, labels, forward_basis):
        """Integer inputs: per target the best floor / ceiling combination under the forward model
        of its cluster, inside the cluster's integer input range."""
        n = self.n_inputs_
        varied = min(n, QUANTIZE_MAX_VARIED)
        combos = ((np.arange(1 << varied)[:, None] >> np.arange(varied)) & 1).astype(bool)  # (C, v)
        out = np.empty_like(inputs)
        for k, cluster in enumerate(self.clusters_):
            rows = np.flatnonzero(labels == k)
            if not rows.size:
                continue
            low, high = np.ceil(cluster.input_min), np.floor(cluster.input_max)
            u = np.clip(inputs[rows], low, high)
            floor, ceil = np.clip(np.floor(u), low, high), np.clip(np.ceil(u), low, high)
            rounded = np.clip(np.floor(u + 0.5), low, high)
            # the inputs whose fraction lies nearest a half vary, the others are rounded
            order = np.argsort(np.abs(u - np.floor(u) - 0.5), axis=1, kind="stable")[:, :varied]
            grid = np.repeat(rounded[:, None, :], len(combos), axis=1)  # (m, C, n)
            pick = np.where(combos[None, :, :], np.take_along_axis(ceil, order, 1)[:, None, :],
                            np.take_along_axis(floor, order, 1)[:, None, :])
            np.put_along_axis(grid, np.repeat(order[:, None, :], len(combos), axis=1), pick, axis=2)
            flat = grid.reshape(-1, n)
            tips = cluster.forward(forward_basis, self.scaling_, self.scaling_.scale(flat),
                                   self.output_clamp)
            error = tip_errors(np.repeat(y[rows], len(combos), axis=0), tips).reshape(len(rows), -1)
            out[rows] = grid[np.arange(len(rows)), np.argmin(error, axis=1)]
        return out

    def score(self, X, y):
        """Minus the mean Euclidean tip error (mm, averaged over points): higher is better."""
        y = self._check_shapes(y) if hasattr(self, "n_points_") else y
        return -float(np.mean(tip_errors(y, self.predict(X))))

    def __sklearn_tags__(self):
        # y is 2-D, one shape vector of 3P coordinates per row: never a single target. (The tags
        # cannot say "a multiple of 3 wide"; tests/host/test_sklearn_checks.py shows how the
        # checks are run.)
        tags = super().__sklearn_tags__()
        tags.target_tags.required = True
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = False
        return tags

    # -------------------------------------------------------------------------- storage
    _CENTROIDS = Stored(float, ("n_clusters", "n_inputs"))

    def to_dict(self) -> dict:
        """The fitted model as JSON-ready data: parameters and fitted parts (see `from_dict`)."""
        check_is_fitted(self, "clusters_")
        params = {}
        for name, value in self.get_params().items():
            if isinstance(value, (np.integer, np.bool_)):
                value = value.item()
            if value is not None and not isinstance(value, (bool, int, float, str)):
                raise ValueError(f"parameter {name}={value!r} cannot be stored; only numbers, "
                                 "strings, booleans and None (e.g. an integer random_state)")
            params[name] = value
        return {"params": params, "n_points": self.n_points_, "scaling": self.scaling_.to_dict(),
                "centroids": value_to_json(self.centroids_, self._CENTROIDS),
                "clusters": [cluster.to_dict() for cluster in self.clusters_],
                "tree": self.tree_.to_dict()}

    @classmethod
    def from_dict(cls, content) -> "LocalPolynomialKinematics":
        """A fitted estimator from `to_dict` data; FormatError (a ValueError) names what is wrong.

        Parameters missing from `content` take their constructor default (a parameter added
        later reads older data that way); unknown ones are refused."""
        if not isinstance(content, dict):
            raise FormatError("model is not a JSON object")
        known = {"params", "n_points", "scaling", "centroids", "clusters", "tree"}
        unknown = sorted(set(content) - known)
        if unknown:
            raise FormatError(f"model has unknown field(s) {', '.join(map(repr, unknown))}")
        missing = sorted(known - set(content))
        if missing:
            raise FormatError(f"model is missing {', '.join(map(repr, missing))}")
        params = content["params"]
        if not isinstance(params, dict):
            raise FormatError("model 'params' is not a JSON object")
        unknown = sorted(set(params) - set(cls().get_params()))
        if unknown:
            raise FormatError(f"model 'params' has unknown parameter(s) {', '.join(map(repr, unknown))}")
        estimator = cls(**params)
        try:
            estimator._validate_params()
        except ValueError as error:
            raise FormatError(f"model 'params': {error}") from None
        seed = estimator.random_state
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
            raise FormatError(f"model 'params': random_state must be an integer or null, got {seed!r}")
        n_points = value_from_json(content["n_points"], Stored(int), "model", "n_points", {})
        if not 1 <= n_points <= MAX_POINTS:
            raise FormatError(f"model 'n_points' must be 1..{MAX_POINTS}, got {n_points}")
        dims = {"n_outputs": 3 * n_points, "n_clusters": estimator.n_clusters}
        scaling = InputScaling.from_dict(content["scaling"], "scaling", dims)
        if not 1 <= dims["n_inputs"] <= MAX_INPUTS:
            raise FormatError(f"scaling holds {dims['n_inputs']} inputs, expected 1..{MAX_INPUTS}")
        estimator._set_shape(dims["n_inputs"], n_points)
        dims["n_forward"] = n_terms(estimator.n_inputs_, estimator.order)
        dims["n_inverse"] = n_terms(estimator.n_inputs_, estimator.ik_order_)
        centroids = value_from_json(content["centroids"], cls._CENTROIDS, "model", "centroids", dims)
        clusters_raw = content["clusters"]
        if not isinstance(clusters_raw, list) or len(clusters_raw) != estimator.n_clusters:
            raise FormatError(f"model 'clusters' must be a list of {estimator.n_clusters} clusters")
        clusters = [LocalModel.from_dict(raw, f"cluster {k}", dims) for k, raw in enumerate(clusters_raw)]
        if estimator.ik_order_ == estimator.order:  # one weight table, as at fit time
            for k, cluster in enumerate(clusters):
                if not np.array_equal(cluster.inverse_weights, cluster.forward_weights):
                    raise FormatError(f"cluster {k} 'inverse_weights' differ from its "
                                      "'forward_weights' although ik_order equals order")
                cluster.inverse_weights = cluster.forward_weights
        estimator.tree_ = FlatTree.from_dict(content["tree"], "tree", dims)
        estimator.scaling_, estimator.centroids_, estimator.clusters_ = scaling, centroids, clusters
        estimator.labels_ = None
        return estimator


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
