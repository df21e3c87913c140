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


def partition(scaled_inputs: np.ndarray, n_clusters: int, k_min: int, order: int,
              neighbourhood: bool = False, random_state=None) -> Partition:
    """Cluster scaled inputs so every cluster trains on >= k_min samples (see module doc)."""
    n = scaled_inputs.shape[0]

    def failure():
        return ClusteringError(f"cannot split {n} samples into {n_clusters} clusters for order "
                               f"{order} (k_min = {k_min})")

    if n < k_min or (not neighbourhood and n < n_clusters * k_min):
        raise failure()
    rng = check_random_state(random_state)
    for _ in range(MAX_DRAWS):
        seed = int(rng.randint(np.iinfo(np.int32).max))
        labels, centroids = _kmeans(scaled_inputs, n_clusters, seed)
        sizes = np.bincount(labels, minlength=n_clusters)
        if neighbourhood:
            return Partition(labels, centroids, _neighbourhoods(scaled_inputs, centroids, sizes, k_min), seed)
        if sizes.min() >= k_min:
            members = [np.flatnonzero(labels == k) for k in range(n_clusters)]
            return Partition(labels, centroids, members, seed)
    raise failure()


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
