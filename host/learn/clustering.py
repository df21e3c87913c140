"""Partition of the actuator space into local regions (thesis section 2.2.2, eq. 2.41).

K-means (k-means++ initialisation, one initialisation per draw) runs on the scaled actuator
inputs. Every cluster must hold at least k_min samples (eq. 2.41) for its polynomial to be fully
determined, so a draw with a small cluster is repeated with a new seed derived from
`random_state`, at most `MAX_DRAWS` times.

With ``neighbourhood=True`` (as in Holsten et al.'s implementation) each local model trains on the
samples nearest its centroid, max(round((sqrt(n_k) + 1)^2), k_min) of them, n_k being the cluster's
own size, so neighbouring models overlap; the k-means labels still define the regions (and the
tree's classes). Measured on the simulated module it made the forward error worse, see the
`host.learn.estimator` docstring for the figures.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from sklearn.cluster import KMeans
from sklearn.utils import check_random_state

MAX_DRAWS = 30


class ClusteringError(ValueError):
    """The samples cannot be split into clusters that all hold k_min samples."""


@dataclass
class Partition:
    labels: np.ndarray  # (n,) k-means label of every sample
    centroids: np.ndarray  # (K, N) in scaled input units
    members: list  # per cluster: indices of the samples its local model trains on
    seed: int  # seed of the accepted draw
    draw: int = 0  # index of the accepted draw in its `KMeansDraws` sequence


class KMeansDraws:
    """The seeded sequence of k-means draws `partition` tries, each computed once on demand.

    Draw i uses the i-th seed drawn from `random_state`, whatever k_min is asked for, so several
    polynomial orders (several k_min) can share one sequence: `partition(k_min, order)` returns
    the first draw whose clusters all hold k_min samples, exactly what `partition()` returns for
    that k_min alone, and a higher order redraws only when that draw has a cluster too small.
    """

    def __init__(self, scaled_inputs: np.ndarray, n_clusters: int, random_state=None):
        self.scaled_inputs = scaled_inputs
        self.n_clusters = n_clusters
        self._rng = check_random_state(random_state)
        self.draws = []  # (seed, labels, centroids, sizes) of the draws made so far
        self.seconds = []  # time each of those draws took

    def draw(self, index: int):
        """(seed, labels, centroids, cluster sizes) of draw `index` (0-based)."""
        while len(self.draws) <= index:
            start = time.perf_counter()
            seed = int(self._rng.randint(np.iinfo(np.int32).max))
            labels, centroids = _kmeans(self.scaled_inputs, self.n_clusters, seed)
            self.seconds.append(time.perf_counter() - start)
            self.draws.append((seed, labels, centroids, np.bincount(labels, minlength=self.n_clusters)))
        return self.draws[index]

    def partition(self, k_min: int, order: int, neighbourhood: bool = False) -> Partition:
        """First draw whose clusters train on >= k_min samples (see module doc); else the error."""
        n = self.scaled_inputs.shape[0]
        if n < k_min or (not neighbourhood and n < self.n_clusters * k_min):
            raise self._failure(k_min, order)
        for index in range(MAX_DRAWS):
            seed, labels, centroids, sizes = self.draw(index)
            if neighbourhood:
                members = _neighbourhoods(self.scaled_inputs, centroids, sizes, k_min)
                return Partition(labels, centroids, members, seed, index)
            if sizes.min() >= k_min:
                members = [np.flatnonzero(labels == k) for k in range(self.n_clusters)]
                return Partition(labels, centroids, members, seed, index)
        raise self._failure(k_min, order)

    def _failure(self, k_min, order):
        return ClusteringError(f"cannot split {self.scaled_inputs.shape[0]} samples into "
                               f"{self.n_clusters} clusters for order {order} (k_min = {k_min})")


def partition(scaled_inputs: np.ndarray, n_clusters: int, k_min: int, order: int,
              neighbourhood: bool = False, random_state=None) -> Partition:
    """Cluster scaled inputs so every cluster trains on >= k_min samples (see module doc)."""
    return KMeansDraws(scaled_inputs, n_clusters, random_state).partition(k_min, order, neighbourhood)


def _kmeans(scaled_inputs: np.ndarray, n_clusters: int, seed: int):
    if n_clusters == 1:
        return np.zeros(len(scaled_inputs), dtype=np.int64), scaled_inputs.mean(axis=0, keepdims=True)
    model = KMeans(n_clusters=n_clusters, init="k-means++", n_init=1, random_state=seed)
    labels = model.fit_predict(scaled_inputs)
    return labels.astype(np.int64), np.ascontiguousarray(model.cluster_centers_)


def _neighbourhoods(scaled_inputs, centroids, sizes, k_min):
    n = len(scaled_inputs)
    members = []
    for k, size in enumerate(sizes):
        count = min(n, max(int(np.floor((np.sqrt(size) + 1.0) ** 2 + 0.5)), k_min))
        distance = np.sum((scaled_inputs - centroids[k]) ** 2, axis=1)
        nearest = np.argpartition(distance, count - 1)[:count] if count < n else np.arange(n)
        members.append(np.sort(nearest))
    return members


def nearest_centroid(scaled_inputs: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    """Cluster whose centroid is nearest each scaled input (used for the forward model)."""
    distance = ((scaled_inputs[:, None, :] - centroids[None, :, :]) ** 2).sum(axis=2)
    return np.argmin(distance, axis=1)
