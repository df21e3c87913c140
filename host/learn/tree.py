"""Pre-trained classification tree: shape vector -> cluster label (thesis section 2.2.4).

A Gini `DecisionTreeClassifier` is grown on the training shape vectors with the k-means labels as
classes, then pruned by minimal cost-complexity pruning. ccp_alpha is chosen on held-out data: a
deterministic split of the training set (every fifth sample, index % 5 == 4, is held out; the tree
with the best held-out accuracy wins, ties go to the larger alpha, i.e. the smaller tree). The
chosen alpha is then used to refit the tree on the whole training set.

The held-out accuracy of every candidate alpha comes from ONE tree grown on the rest: pruning only
collapses nodes of that tree, so the sequence of weakest-link prunes scikit-learn performs
(`_pruning_sequence`, same arithmetic as its `_cost_complexity_prune`) says, for each alpha, which
nodes are leaves, and a held-out sample is classified by the shallowest collapsed node on its
path. That gives the same choice as refitting one pruned tree per candidate (as up to 2026-12-14:
40 fits of ~20 ms each on 4480 samples; the test suite compares both) at the cost of one fit.

The fitted tree is kept as flat arrays (the layout the model file and the firmware use): node i is
a leaf when children_left[i] == -1; otherwise go left when s[feature[i]] <= threshold[i].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from sklearn.tree import DecisionTreeClassifier

from host.firmware_constants import MAX_CANDIDATES as CANDIDATE_SLOTS  # per leaf, on the board

from .serial import FormatError, StoredPart, stored

HOLD_OUT_EVERY = 5
MAX_CANDIDATE_ALPHAS = 40


@dataclass
class FlatTree(StoredPart):
    """The pruned tree as flat node arrays; every field is saved by `to_dict`.

    Dimensions: n_nodes; `from_dict` also needs n_clusters and n_outputs (the 3P features).
    """

    children_left: np.ndarray = stored(int, ("n_nodes",))  # -1 at leaves
    children_right: np.ndarray = stored(int, ("n_nodes",))  # -1 at leaves
    feature: np.ndarray = stored(int, ("n_nodes",))  # -1 at leaves
    threshold: np.ndarray = stored(float, ("n_nodes",))  # 0 at leaves
    leaf_class: np.ndarray = stored(int, ("n_nodes",))  # cluster label of each node's majority
    ccp_alpha: float = stored(float, default=0.0)
    # Per leaf, the clusters worth trying for a target that lands there, best first: its classes
    # by training count (the first is leaf_class), then the clusters whose training tips lie
    # nearest the leaf's; -1 pads, inner nodes are all -1. None for a tree read from a file
    # written before they were kept: then only leaf_class is a candidate.
    leaf_candidates: np.ndarray | None = stored(int, ("n_nodes", "n_candidate_slots"), default=None)

    def _check(self, where, dims):
        """Children after their parent (so the walk ends), both or neither, features and
        classes in range: what `predict` and the board's walk rely on."""
        n_nodes, n_clusters, n_outputs = dims["n_nodes"], dims["n_clusters"], dims["n_outputs"]
        inner = self.children_left >= 0
        node = np.arange(n_nodes)
        if (n_nodes == 0 or self.leaf_class.min() < 0 or self.leaf_class.max() >= n_clusters
                or np.any(inner != (self.children_right >= 0))
                or np.any(self.children_left[~inner] != -1) or np.any(self.children_right[~inner] != -1)
                or np.any(self.children_left >= n_nodes) or np.any(self.children_right >= n_nodes)
                or np.any(self.children_left[inner] <= node[inner])
                or np.any(self.children_right[inner] <= node[inner])
                or np.any(self.feature[inner] < 0) or np.any(self.feature >= n_outputs)):
            raise FormatError(f"{where} arrays are inconsistent with {n_clusters} clusters "
                              f"and {n_outputs} outputs")
        if self.leaf_candidates is not None:
            c = self.leaf_candidates
            padded = c < 0
            distinct = np.sort(np.where(padded, -1 - np.arange(c.shape[1]), c), axis=1)  # pads unique
            if (c.shape[1] < 1 or c.min() < -1 or c.max() >= n_clusters
                    or np.any(c[inner] != -1) or np.any(c[~inner, 0] != self.leaf_class[~inner])
                    or np.any(padded[:, :-1] & ~padded[:, 1:])  # padding only at the end
                    or np.any(np.diff(distinct, axis=1) == 0)):
                raise FormatError(f"{where} 'leaf_candidates' must list, per leaf, its class first "
                                  f"and then distinct clusters of {n_clusters}, padded with -1")

    @property
    def n_nodes(self) -> int:
        return len(self.children_left)

    @property
    def depth(self) -> int:
        depth = np.zeros(self.n_nodes, dtype=np.int64)
        for node in range(self.n_nodes):  # children always come after their parent
            if self.children_left[node] >= 0:
                depth[self.children_left[node]] = depth[self.children_right[node]] = depth[node] + 1
        return int(depth.max())

    def predict(self, shapes: np.ndarray) -> np.ndarray:
        """The cluster of each shape vector (its leaf's class)."""
        return self.leaf_class[self.leaf_node(shapes)]

    def leaf_node(self, shapes: np.ndarray) -> np.ndarray:
        """The leaf node each shape vector lands in."""
        # scikit-learn (and the board) compare float32 inputs with the float64 thresholds; doing
        # the same keeps host, sklearn and firmware in agreement exactly at the split values.
        shapes = np.asarray(shapes, dtype=np.float32).astype(np.float64)
        node = np.zeros(len(shapes), dtype=np.int64)
        rows = np.arange(len(shapes))
        for _ in range(self.depth):
            feature = self.feature[node]
            inner = feature >= 0
            go_left = shapes[rows, np.maximum(feature, 0)] <= self.threshold[node]
            node = np.where(inner, np.where(go_left, self.children_left[node],
                                            self.children_right[node]), node)
        return node


def _node_classes(tree: DecisionTreeClassifier) -> np.ndarray:
    """Majority class of every node, as sklearn's predict picks it (first maximum)."""
    return tree.classes_[np.argmax(tree.tree_.value[:, 0, :], axis=1)].astype(np.int64)


def _flatten(tree: DecisionTreeClassifier, ccp_alpha: float,
             leaf_candidates: np.ndarray | None = None) -> FlatTree:
    t = tree.tree_
    leaf = t.children_left < 0
    return FlatTree(
        children_left=np.where(leaf, -1, t.children_left).astype(np.int64),
        children_right=np.where(leaf, -1, t.children_right).astype(np.int64),
        feature=np.where(leaf, -1, t.feature).astype(np.int64),
        threshold=np.where(leaf, 0.0, t.threshold).astype(np.float64),
        leaf_class=_node_classes(tree),
        ccp_alpha=float(ccp_alpha),
        leaf_candidates=leaf_candidates,
    )


def leaf_candidates(tree: DecisionTreeClassifier, shapes: np.ndarray, labels: np.ndarray,
                    slots: int = CANDIDATE_SLOTS) -> np.ndarray:
    """(n_nodes, slots) candidate clusters per leaf (see FlatTree.leaf_candidates).

    Near a border between clusters the tree's class may be a cluster whose local model
    extrapolates there; the leaf's training counts name the clusters whose inputs reach its
    region, and where those are fewer than the slots, the clusters with a training tip nearest
    the leaf's own tips fill up (adjacency in the output space).
    """
    t = tree.tree_
    n_nodes = t.node_count
    out = np.full((n_nodes, slots), -1, dtype=np.int64)
    classes = tree.classes_.astype(np.int64)
    leaves = np.flatnonzero(t.children_left < 0)
    leaf_of = tree.apply(shapes.astype(np.float32))
    centres = np.array([shapes[leaf_of == node].mean(axis=0) if np.any(leaf_of == node)
                        else np.full(shapes.shape[1], np.nan) for node in leaves])
    # distance from each leaf's centre to the nearest training tip of every cluster
    nearest = np.full((len(leaves), len(classes)), np.inf)
    usable = np.all(np.isfinite(centres), axis=1)
    for j, k in enumerate(classes):
        tips = shapes[labels == k]
        if len(tips) and usable.any():
            nearest[usable, j] = cKDTree(tips).query(centres[usable])[0]
    counts = t.value[:, 0, :]
    for row, node in enumerate(leaves):
        # by count, ties by cluster number; argmax order first so slot 0 is predict's class
        by_count = [int(classes[j]) for j in np.lexsort((classes, -counts[node])) if counts[node, j] > 0]
        majority = int(classes[np.argmax(counts[node])])
        ranked = [majority] + [c for c in by_count if c != majority]
        ranked += [int(classes[j]) for j in np.argsort(nearest[row], kind="stable")
                   if int(classes[j]) not in ranked]
        ranked = ranked[:slots]
        out[node, :len(ranked)] = ranked
    return out


def _pruning_sequence(tree) -> tuple[np.ndarray, np.ndarray]:
    """Weakest-link pruning of a grown sklearn `Tree` down to its root: (alphas, nodes) per step.

    Step j collapses node nodes[j] at effective alpha alphas[j]. The float operations and their
    order follow scikit-learn's `_cost_complexity_prune`, so the alphas equal those of
    `cost_complexity_pruning_path` (after its leading 0) bit for bit and a tree refit with
    ccp_alpha = a is this tree after the steps before the first alpha > a.
    """
    left, right = tree.children_left, tree.children_right
    n_nodes = tree.node_count
    weights = tree.weighted_n_node_samples
    r_node = weights * tree.impurity / weights[0]
    parent = np.full(n_nodes, -1, dtype=np.int64)
    inner = left >= 0
    parent[left[inner]] = np.flatnonzero(inner)
    parent[right[inner]] = np.flatnonzero(inner)
    parent_list, r_node_list = parent.tolist(), r_node.tolist()
    r_branch = [0.0] * n_nodes
    n_leaves = [0] * n_nodes
    for leaf in np.flatnonzero(~inner).tolist():  # leaves in index order, as sklearn sums them
        r_branch[leaf] = r_node_list[leaf]
        node = leaf
        while node != 0:
            node = parent_list[node]
            r_branch[node] += r_node_list[leaf]
            n_leaves[node] += 1
    r_branch = np.array(r_branch)
    n_leaves = np.array(n_leaves, dtype=np.int64)
    ancestors = [None] * n_nodes
    candidate = inner.copy()
    left_list, right_list = left.tolist(), right.tolist()
    alphas, nodes = [], []
    while candidate[0]:
        index = np.flatnonzero(candidate)
        subtree_alpha = (r_node[index] - r_branch[index]) / (n_leaves[index] - 1)
        pruned = int(index[np.argmin(subtree_alpha)])  # first minimum, like sklearn's strict <
        alphas.append(float(subtree_alpha.min()))
        nodes.append(pruned)
        stack = [pruned]
        while stack:  # the branch below `pruned` leaves the tree
            node = stack.pop()
            if candidate[node]:
                candidate[node] = False
                stack += [left_list[node], right_list[node]]
        if ancestors[pruned] is None:
            chain, node = [], parent_list[pruned]
            while node != -1:
                chain.append(node)
                node = parent_list[node]
            ancestors[pruned] = np.array(chain, dtype=np.int64)
        up = ancestors[pruned]
        n_leaves[up] -= n_leaves[pruned] - 1
        n_leaves[pruned] = 0
        r_diff = r_node[pruned] - r_branch[pruned]
        r_branch[pruned] = r_node[pruned]
        r_branch[up] += r_diff
    return np.array(alphas), np.array(nodes, dtype=np.int64)


def _candidate_alphas(step_alphas: np.ndarray) -> np.ndarray:
    alphas = np.unique(np.maximum(np.concatenate([[0.0], step_alphas]), 0.0))
    if len(alphas) > MAX_CANDIDATE_ALPHAS:  # long paths: an evenly spread subset suffices
        alphas = alphas[np.unique(np.linspace(0, len(alphas) - 1, MAX_CANDIDATE_ALPHAS).round()
                                  .astype(int))]
    return alphas


def _held_out_accuracies(grown: DecisionTreeClassifier, step_alphas: np.ndarray,
                         step_nodes: np.ndarray, alphas: np.ndarray, shapes: np.ndarray,
                         labels: np.ndarray) -> np.ndarray:
    """Held-out accuracy of `grown` pruned with each of `alphas` (see module doc)."""
    collapse_step = np.full(grown.tree_.node_count, np.iinfo(np.int64).max)
    collapse_step[step_nodes] = np.arange(len(step_nodes))
    paths = grown.decision_path(shapes)  # CSR rows: node ids ascending = root to leaf
    nodes, starts = paths.indices.astype(np.int64), paths.indptr[:-1]
    leaf = nodes[paths.indptr[1:] - 1]
    node_class = _node_classes(grown)
    never = grown.tree_.node_count
    accuracies = np.empty(len(alphas))
    for i, alpha in enumerate(alphas):
        # sklearn skips pruning for ccp_alpha == 0 and otherwise stops at the first alpha > a
        n_steps = 0 if alpha == 0.0 else int(np.argmax(np.append(step_alphas, np.inf) > alpha))
        collapsed = np.where(collapse_step[nodes] < n_steps, nodes, never)
        stop = np.minimum.reduceat(collapsed, starts)
        stop = np.where(stop == never, leaf, stop)
        accuracies[i] = np.mean(node_class[stop] == labels)
    return accuracies


def fit_tree(shapes: np.ndarray, labels: np.ndarray, random_state: int = 0) -> FlatTree:
    """Grow, prune (ccp_alpha on a deterministic hold-out, see module doc) and flatten."""
    n = len(labels)
    if len(np.unique(labels)) == 1:
        only = np.full((1, CANDIDATE_SLOTS), -1, dtype=np.int64)
        only[0, 0] = int(labels[0])
        return FlatTree(np.array([-1]), np.array([-1]), np.array([-1]), np.array([0.0]),
                        np.array([int(labels[0])]), leaf_candidates=only)
    held_out = np.arange(n) % HOLD_OUT_EVERY == HOLD_OUT_EVERY - 1
    best_alpha = 0.0
    if held_out.sum() >= 1 and len(np.unique(labels[~held_out])) > 1:
        grown = DecisionTreeClassifier(criterion="gini", random_state=random_state)
        grown.fit(shapes[~held_out], labels[~held_out])
        step_alphas, step_nodes = _pruning_sequence(grown.tree_)
        alphas = _candidate_alphas(step_alphas)
        accuracies = _held_out_accuracies(grown, step_alphas, step_nodes, alphas,
                                          shapes[held_out], labels[held_out])
        best_alpha = float(alphas[len(alphas) - 1 - np.argmax(accuracies[::-1])])  # ties: larger
    final = DecisionTreeClassifier(criterion="gini", ccp_alpha=best_alpha, random_state=random_state)
    final.fit(shapes, labels)
    return _flatten(final, best_alpha, leaf_candidates(final, shapes, labels))
