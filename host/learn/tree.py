"""Pre-trained classification tree: shape vector -> cluster label (thesis section 2.2.4).

A Gini `DecisionTreeClassifier` is grown on the training shape vectors with the k-means labels as
classes, then pruned by minimal cost-complexity pruning. ccp_alpha is chosen on held-out data: a
deterministic split of the training set (every fifth sample, index % 5 == 4, is held out; the tree
with the best held-out accuracy wins, ties go to the larger alpha, i.e. the smaller tree). The
chosen alpha is then used to refit the tree on the whole training set.

The fitted tree is kept as flat arrays (the layout the model file and the firmware use): node i is
a leaf when children_left[i] == -1; otherwise go left when s[feature[i]] <= threshold[i].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.tree import DecisionTreeClassifier

HOLD_OUT_EVERY = 5
MAX_CANDIDATE_ALPHAS = 40


@dataclass
class FlatTree:
    children_left: np.ndarray  # int64, -1 at leaves
    children_right: np.ndarray  # int64, -1 at leaves
    feature: np.ndarray  # int64, -1 at leaves
    threshold: np.ndarray  # float64, 0 at leaves
    leaf_class: np.ndarray  # int64 cluster label of each node's majority class
    ccp_alpha: float = 0.0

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
        return self.leaf_class[node]


def _flatten(tree: DecisionTreeClassifier, ccp_alpha: float) -> FlatTree:
    t = tree.tree_
    leaf = t.children_left < 0
    return FlatTree(
        children_left=np.where(leaf, -1, t.children_left).astype(np.int64),
        children_right=np.where(leaf, -1, t.children_right).astype(np.int64),
        feature=np.where(leaf, -1, t.feature).astype(np.int64),
        threshold=np.where(leaf, 0.0, t.threshold).astype(np.float64),
        leaf_class=tree.classes_[np.argmax(t.value[:, 0, :], axis=1)].astype(np.int64),
        ccp_alpha=float(ccp_alpha),
    )


def fit_tree(shapes: np.ndarray, labels: np.ndarray, random_state: int = 0) -> FlatTree:
    """Grow, prune (ccp_alpha on a deterministic hold-out, see module doc) and flatten."""
    n = len(labels)
    if len(np.unique(labels)) == 1:
        return FlatTree(np.array([-1]), np.array([-1]), np.array([-1]), np.array([0.0]),
                        np.array([int(labels[0])]))
    held_out = np.arange(n) % HOLD_OUT_EVERY == HOLD_OUT_EVERY - 1
    best_alpha = 0.0
    if held_out.sum() >= 1 and len(np.unique(labels[~held_out])) > 1:
        grower = DecisionTreeClassifier(criterion="gini", random_state=random_state)
        path = grower.cost_complexity_pruning_path(shapes[~held_out], labels[~held_out])
        alphas = np.unique(np.maximum(path.ccp_alphas, 0.0))
        if len(alphas) > MAX_CANDIDATE_ALPHAS:  # long paths: an evenly spread subset suffices
            alphas = alphas[np.unique(np.linspace(0, len(alphas) - 1, MAX_CANDIDATE_ALPHAS).round()
                                      .astype(int))]
        best_accuracy = -1.0
        for alpha in alphas:
            candidate = DecisionTreeClassifier(criterion="gini", ccp_alpha=alpha,
                                               random_state=random_state)
            candidate.fit(shapes[~held_out], labels[~held_out])
            accuracy = np.mean(candidate.predict(shapes[held_out]) == labels[held_out])
            if accuracy >= best_accuracy:
                best_accuracy, best_alpha = accuracy, float(alpha)
    final = DecisionTreeClassifier(criterion="gini", ccp_alpha=best_alpha, random_state=random_state)
    final.fit(shapes, labels)
    return _flatten(final, best_alpha)
