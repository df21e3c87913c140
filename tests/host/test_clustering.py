"""Clustering: every cluster holds k_min samples, seeded redraws, the 30-try error, neighbourhoods."""

import numpy as np
import pytest

from host.learn.basis import n_terms
from host.learn.clustering import MAX_DRAWS, ClusteringError, partition


def test_every_cluster_holds_k_min_and_seed_reproduces():
    x = np.random.default_rng(0).uniform(-1, 1, size=(600, 3))
    k_min = n_terms(3, 3)
    first = partition(x, 8, k_min, 3, random_state=5)
    assert np.bincount(first.labels, minlength=8).min() >= k_min
    assert all(len(rows) >= k_min for rows in first.members)
    assert np.array_equal(np.sort(np.concatenate(first.members)), np.arange(600))
    again = partition(x, 8, k_min, 3, random_state=5)
    assert np.array_equal(first.labels, again.labels) and first.seed == again.seed


def test_redraws_with_new_seeds_until_clusters_are_large_enough(monkeypatch):
    from host.learn import clustering

    x = np.random.default_rng(2).uniform(-1, 1, size=(200, 2))
    seeds = []
    real_kmeans = clustering._kmeans

    def first_two_draws_unbalanced(data, n_clusters, seed):
        seeds.append(seed)
        if len(seeds) <= 2:
            labels = np.zeros(len(data), dtype=np.int64)
            labels[:5] = 1  # cluster 1 holds only 5 samples
            return labels, np.zeros((n_clusters, data.shape[1]))
        return real_kmeans(data, n_clusters, seed)

    monkeypatch.setattr(clustering, "_kmeans", first_two_draws_unbalanced)
    result = partition(x, 2, 30, 2, random_state=0)
    assert len(seeds) == 3 and len(set(seeds)) == 3 and result.seed == seeds[-1]
    assert np.bincount(result.labels).min() >= 30


def test_impossible_split_reports_real_numbers():
    # 300 samples in one tight blob plus 5 far outliers: k-means always puts the outliers in a
    # cluster of their own, which is below k_min = 20 for every draw.
    rng = np.random.default_rng(1)
    x = np.vstack([0.01 * rng.normal(size=(300, 3)), 5 + 0.01 * rng.normal(size=(5, 3))])
    with pytest.raises(ClusteringError) as caught:
        partition(x, 2, 20, 3, random_state=0)
    assert str(caught.value) == "cannot split 305 samples into 2 clusters for order 3 (k_min = 20)"
    assert MAX_DRAWS == 30


def test_too_few_samples_fails_without_drawing():
    x = np.zeros((30, 3))
    with pytest.raises(ClusteringError, match="cannot split 30 samples into 2 clusters for order 3 \\(k_min = 20\\)"):
        partition(x, 2, 20, 3)


def test_neighbourhood_members_overlap_and_follow_the_size_rule():
    x = np.random.default_rng(4).uniform(-1, 1, size=(400, 2))
    result = partition(x, 4, 10, 3, neighbourhood=True, random_state=1)
    sizes = np.bincount(result.labels, minlength=4)
    for k, rows in enumerate(result.members):
        assert len(rows) == min(400, max(int(np.floor((np.sqrt(sizes[k]) + 1) ** 2 + 0.5)), 10))
        own = np.flatnonzero(result.labels == k)
        distance = np.linalg.norm(x - result.centroids[k], axis=1)
        assert distance[rows].max() <= np.sort(distance)[len(rows) - 1] + 1e-12
        assert len(np.intersect1d(rows, own)) >= 0.9 * len(own)
    assert sum(len(rows) for rows in result.members) > 400  # neighbours overlap


def test_draw_sequence_serves_every_k_min_as_partition_alone():
    from host.learn.clustering import KMeansDraws

    x = np.random.default_rng(3).uniform(-1, 1, size=(400, 3))
    draws = KMeansDraws(x, 12, random_state=11)
    for order in (1, 2, 3):  # k_min 4, 10, 20 with ~33 samples per cluster
        k_min = n_terms(3, order)
        shared = draws.partition(k_min, order)
        alone = partition(x, 12, k_min, order, random_state=11)
        assert shared.seed == alone.seed and shared.draw == alone.draw
        assert np.array_equal(shared.labels, alone.labels)
        assert all(np.array_equal(a, b) for a, b in zip(shared.members, alone.members))
        assert len(draws.draws) == shared.draw + 1  # no draw beyond the accepted one
    assert len(draws.seconds) == len(draws.draws)
    with pytest.raises(ClusteringError, match="cannot split 400 samples into 12 clusters for order 4"):
        draws.partition(n_terms(3, 4), 4)  # k_min 35 > 400 / 12: fails without drawing
    assert len(draws.draws) == shared.draw + 1


def test_higher_k_min_redraws_only_when_a_cluster_is_too_small(monkeypatch):
    from host.learn import clustering

    x = np.random.default_rng(2).uniform(-1, 1, size=(200, 2))
    calls = []
    real_kmeans = clustering._kmeans

    def first_draw_has_a_small_cluster(data, n_clusters, seed):
        calls.append(seed)
        if len(calls) == 1:
            labels = np.zeros(len(data), dtype=np.int64)
            labels[:20] = 1  # cluster 1 holds 20 samples: enough for k_min 10, not for 30
            return labels, np.zeros((n_clusters, data.shape[1]))
        return real_kmeans(data, n_clusters, seed)

    monkeypatch.setattr(clustering, "_kmeans", first_draw_has_a_small_cluster)
    draws = clustering.KMeansDraws(x, 2, random_state=0)
    assert draws.partition(10, 1).draw == 0 and len(calls) == 1
    assert draws.partition(30, 2).draw == 1 and len(calls) == 2
    assert draws.partition(10, 1).draw == 0 and len(calls) == 2  # cached, not redrawn
