"""The board's inverse, on the host, in the board's numerics.

`BoardReference(image).inverse(targets, max_digit)` computes what `rig::Model::inverse`
(`firmware/lib/rig_core/src/model.cpp`) answers for each target, vectorised over the targets:
every arithmetic step is a float32 operation in the order Eigen 3.4.0 evaluates the C++ code's
expressions (numpy float32 elementwise operations round like the Cortex-M3's soft-float library
and like x86 SSE, and neither fuses a multiply-add), so the digits agree bit for bit. Change one,
change the other; the agreement tests (`tests/rig/test_model_path.py`,
`tests/rig/test_board_grid_bit_exact.py`) run both on 10,000 targets per model.

The polynomial (monomials, tip, Jacobian) is integer arithmetic on the image's fixed-point
weights, exact in int64 whatever the order, rounded to float32 once per coordinate; the
nearest-anchor search is integer too. Everything else follows Eigen's order, with
EIGEN_DONT_VECTORIZE (scalar code on x86 and the Cortex-M3 alike):

* a coefficient-based product (`lazyProduct`) over an inner size fixed at 3 (J^T r, J^T J, the
  order-1 inverse A (s - omega), an anchor's Newton step, |r|^2) adds pairwise, e0 + (e1 + e2):
  Eigen unrolls a fixed-size sum by halves (`_sum3`);
* over an inner size known at run time (J delta) it adds in index order from the first product
  (`_sum_in_order`);
* `Eigen::LDLT<Matrix<float, Dynamic, Dynamic, 0, 8, 8>, Lower>` pivots, factors and solves as
  `_solve_ldlt` spells out: with maximum sizes of 8 Eigen counts its inner products as large, so
  the update of a column below the diagonal goes through its matrix-vector kernel (each sum from
  0.0, then subtracted), or through a dot product when one row remains; the triangular solves
  skip a zero right-hand side.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from host import firmware_constants as board
from host.board_model.image import (CENTROID_SCALE, MONOMIAL_SHIFT, NO_CANDIDATE, ModelImage,
                                    float_order_key)
from host.learn.basis import exponents

F32 = np.float32
# rig/model.hpp's refinement numerics, in float32 as the board has them
INITIAL_DAMPING = F32(board.INITIAL_DAMPING)
DAMPING_DOWN = F32(board.DAMPING_DOWN)
DAMPING_UP = F32(board.DAMPING_UP)
MAX_DAMPING = F32(board.MAX_DAMPING)
DIAGONAL_FLOOR = F32(board.DIAGONAL_FLOOR)
RELATIVE_TOLERANCE = F32(board.RELATIVE_TOLERANCE)
SMALL_COST = F32(board.SMALL_COST)
ORDERABLE = F32(board.MAX_ORDERABLE_COST)
QUANTIZE_MAX_CHANNELS = board.MAX_QUANTIZE_CHANNELS
LEFT_MASK, LEFT_IS_NEXT, RIGHT_LEAF = (board.TREE_NODE_LEFT_MASK, board.TREE_NODE_LEFT_IS_NEXT,
                                       board.TREE_NODE_RIGHT_LEAF)
ZERO, POSITIVE, NEGATIVE, INDEFINITE = range(4)  # Eigen's internal::SignMatrix of an LDLT


@dataclass
class BoardAnswer:
    cluster: np.ndarray    # (n,) uint8
    digits: np.ndarray     # (n, N) uint8
    clamped: np.ndarray    # (n,) bool
    predicted_error_mm: np.ndarray  # (n,) float32; NaN for a model without refinement


def _orderable(cost):
    return np.where(cost <= ORDERABLE, cost, F32(np.inf)).astype(F32)


def _clamp_box(value, lo, hi):
    return np.where(~(value >= lo), lo, np.where(value > hi, hi, value)).astype(F32)


def _sum3(e0, e1, e2):
    """A sum of three float32 terms as Eigen unrolls it: e0 + (e1 + e2)."""
    return e0 + (e1 + e2)


def _sum_in_order(terms):
    """A sum over a run-time size as Eigen's reduction runs it: from the first term, in order."""
    total = terms[0]
    for term in terms[1:]:
        total = total + term
    return total


def _round_half_away(value):
    down = np.floor(value)
    return np.where(value - down >= F32(0.5), down + F32(1.0), down).astype(F32)


class _Basis:
    """The monomial structure of rig::Basis (same rule: the lowest variable is the last factor)."""

    def __init__(self, n_inputs: int, order: int):
        table = exponents(n_inputs, order)
        index = {tuple(row): t for t, row in enumerate(table.tolist())}
        self.terms = len(table)
        self.parent = np.zeros(self.terms, dtype=np.int64)
        self.var = np.zeros(self.terms, dtype=np.int64)
        self.derivatives = []  # (term, var, lowered, power), in the board's order
        for t in range(1, self.terms):
            row = table[t].tolist()
            first = True
            for i, e in enumerate(row):
                if e == 0:
                    continue
                lowered = list(row)
                lowered[i] -= 1
                low = index[tuple(lowered)]
                if first:
                    self.parent[t], self.var[t] = low, i
                    first = False
                self.derivatives.append((t, i, low, e))


class BoardReference:
    """The board's inverse of one model image (see the module doc)."""

    def __init__(self, image: ModelImage):
        self.image = image
        self.n = image.channels
        self.basis = _Basis(self.n, image.refine_order) if image.refine_order else None

    @property
    def quantizes(self) -> bool:
        im = self.image
        return bool(im.refine_order and im.quantize and self.n <= QUANTIZE_MAX_CHANNELS)

    # ------------------------------------------------------------------------------- tree
    def leaf_of(self, targets) -> np.ndarray:
        targets = np.asarray(targets, dtype=F32)
        rows = len(targets)
        nodes = self.image.nodes
        if len(nodes) == 0:
            return np.zeros(rows, dtype=np.int64)
        keys = float_order_key(targets).astype(np.int64)
        key_threshold = nodes["key"].astype(np.int64)
        feature = (nodes["left_feature"] >> 14).astype(np.int64)
        left = (nodes["left_feature"] & LEFT_MASK).astype(np.int64)
        right = nodes["right"].astype(np.int64)
        index = np.zeros(rows, dtype=np.int64)
        leaf = np.full(rows, -1, dtype=np.int64)
        active = np.arange(rows)
        while active.size:
            i = index[active]
            go_left = keys[active, feature[i]] <= key_threshold[i]
            left_leaf = go_left & (left[i] != LEFT_IS_NEXT)
            right_leaf = ~go_left & ((right[i] & RIGHT_LEAF) != 0)
            leaf[active[left_leaf]] = left[i][left_leaf]
            leaf[active[right_leaf]] = (right[i] & ~RIGHT_LEAF)[right_leaf]
            index[active] = np.where(go_left, i + 1, right[i])
            active = active[~(left_leaf | right_leaf)]
        return leaf

    def predict_cluster(self, targets) -> np.ndarray:
        return self.image.leaves[self.leaf_of(targets), 0]

    # ---------------------------------------------------------------------------- inverse
    def inverse(self, targets, max_digit) -> BoardAnswer:
        """The board's answer for targets (n, 3) mm under per-channel limits max_digit (N,)."""
        targets = np.ascontiguousarray(targets, dtype=F32)
        if targets.ndim != 2 or targets.shape[1] != 3:
            raise ValueError(f"targets must be (n, 3) mm, got shape {targets.shape}")
        limits = np.asarray(max_digit, dtype=np.int64)
        if limits.shape != (self.n,) or limits.min() < 0 or limits.max() > 255:
            raise ValueError(f"max_digit must be {self.n} integers 0..255, got {max_digit!r}")
        if not self.image.refine_order:
            return self._inverse_order1(targets)
        return self._inverse_refined(targets, limits.astype(F32))

    def _order1_start(self, clusters, targets):
        im = self.image
        gain, offset = im.gain[clusters], im.offset[clusters]
        d = [targets[:, j] - offset[:, j] for j in range(3)]
        return [_sum3(gain[:, i, 0] * d[0], gain[:, i, 1] * d[1], gain[:, i, 2] * d[2])
                for i in range(self.n)]

    def _inverse_order1(self, targets) -> BoardAnswer:
        im = self.image
        clusters = self.predict_cluster(targets).astype(np.int64)
        u = self._order1_start(clusters, targets)
        digits = np.empty((len(targets), self.n), dtype=np.uint8)
        clamped = np.zeros(len(targets), dtype=bool)
        for i in range(self.n):
            lo, hi = im.lower[clusters, i], im.upper[clusters, i]
            value = u[i]
            low = np.isnan(value) | (value < lo)
            high = ~low & (value > hi)
            clamped |= low | high
            value = np.where(low, lo, np.where(high, hi, value)).astype(F32)
            digits[:, i] = _round_half_away(value).astype(np.uint8)
        return BoardAnswer(clusters.astype(np.uint8), digits, clamped,
                           np.full(len(targets), np.nan, dtype=F32))

    def _monomials(self, x):
        """Q28 monomials (int64 holding int32 values) of scaled inputs x, as
        rig::Polynomial::monomials: x * 2^28 truncated, each product shifted back (floor)."""
        b = self.basis
        fixed = (x * F32(1 << MONOMIAL_SHIFT)).astype(np.int64)
        m = np.empty((x.shape[0], b.terms), dtype=np.int64)
        m[:, 0] = 1 << MONOMIAL_SHIFT
        for t in range(1, b.terms):
            m[:, t] = (m[:, b.parent[t]] * fixed[:, b.var[t]]) >> MONOMIAL_SHIFT
        return m

    def _polynomial(self, clusters):
        """(weights (rows, T, 3) int64, scale (rows,) float32) of each row's cluster."""
        im = self.image
        scale = np.ldexp(np.float32(1), -(im.weight_exponents[clusters].astype(np.int64)
                                          + MONOMIAL_SHIFT)).astype(F32)
        return im.weights[clusters].astype(np.int64), scale

    def _residual(self, weights, scale, m, targets):
        """r = f(x) - s: the integer sums (exact) rounded to float32 once, scaled, minus s."""
        sums = np.einsum("rtj,rt->rj", weights, m)
        r = sums.astype(F32) * scale[:, None] - targets
        return r, self._squared_error(r)

    @staticmethod
    def _squared_error(r):
        return _orderable(_sum3(r[:, 0] * r[:, 0], r[:, 1] * r[:, 1], r[:, 2] * r[:, 2]))

    def _jacobian(self, weights, scale, m):
        sums = np.zeros((len(m), 3, self.n), dtype=np.int64)
        for term, var, lowered, power in self.basis.derivatives:
            sums[:, :, var] += weights[:, term, :] * (m[:, lowered] * power)[:, None]
        return sums.astype(F32) * scale[:, None, None]

    @staticmethod
    def _gradient(jac, r):
        return _sum3(jac[:, 0, :] * r[:, 0:1], jac[:, 1, :] * r[:, 1:2], jac[:, 2, :] * r[:, 2:3])

    @staticmethod
    def _pushed_out(x, lo, hi, g):
        return ((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0))

    def _solve_ldlt(self, system, rhs):
        """Eigen::LDLT<MatN, Lower>(system).solve(rhs), row-wise (lower triangle used): ok False
        where Eigen reports a numerical issue or a system that is not positive (semi)definite
        (the step is refused). Pivoting, products and solves in Eigen 3.4.0's order
        (ldlt_inplace<Lower>::unblocked, LDLT::_solve_impl_transposed)."""
        n, count = self.n, len(system)
        mat = system.copy()
        rows = np.arange(count)
        transpositions = np.tile(np.arange(n), (count, 1))
        ok = np.ones(count, dtype=bool)
        if n == 1:
            sign = np.where(mat[:, 0, 0] < 0, NEGATIVE, np.where(mat[:, 0, 0] > 0, POSITIVE, ZERO))
        else:
            sign = np.full(count, ZERO)
            active = np.ones(count, dtype=bool)  # rows that have not returned early
            found_zero = np.zeros(count, dtype=bool)
            for k in range(n):
                # the largest |diagonal| of the corner, the first one on a tie (NaN never wins)
                biggest, pivot = np.abs(mat[:, k, k]), np.full(count, k)
                for j in range(k + 1, n):
                    value = np.abs(mat[:, j, j])
                    take = value > biggest
                    biggest, pivot = np.where(take, value, biggest), np.where(take, j, pivot)
                pivot = np.where(active, pivot, k)
                transpositions[active, k] = pivot[active]
                # the symmetric swap of k and pivot, in the lower triangle
                a, b = mat[rows, k, :k].copy(), mat[rows, pivot, :k].copy()
                mat[rows, k, :k], mat[rows, pivot, :k] = b, a
                for i in range(k + 1, n):
                    below = i > pivot  # col(k).tail(s) <-> col(pivot).tail(s)
                    a, b = mat[rows, i, k].copy(), mat[rows, i, pivot].copy()
                    mat[rows, i, k] = np.where(below, b, a)
                    mat[rows, i, pivot] = np.where(below, a, b)
                a, b = mat[rows, k, k].copy(), mat[rows, pivot, pivot].copy()
                mat[rows, k, k], mat[rows, pivot, pivot] = b, a
                for i in range(k + 1, n):
                    between = i < pivot
                    a, b = mat[rows, i, k].copy(), mat[rows, pivot, i].copy()
                    mat[rows, i, k] = np.where(between, b, a)
                    mat[rows, pivot, i] = np.where(between, a, b)
                remaining = n - k - 1
                if k > 0:
                    temp = [mat[:, j, j] * mat[:, k, j] for j in range(k)]  # D A10^T
                    mat[:, k, k] = np.where(active, mat[:, k, k] - _sum_in_order(
                        [mat[:, k, j] * temp[j] for j in range(k)]), mat[:, k, k])
                    if remaining == 1:  # one row left: a dot product, added with alpha -1
                        dot = _sum_in_order([mat[:, k + 1, j] * temp[j] for j in range(k)])
                        mat[:, k + 1, k] = np.where(active, mat[:, k + 1, k] + -dot, mat[:, k + 1, k])
                    elif remaining > 1:  # the column-major matrix-vector kernel
                        for i in range(k + 1, n):
                            acc = np.zeros(count, dtype=F32)
                            for j in range(k):
                                acc = mat[:, i, j] * temp[j] + acc
                            mat[:, i, k] = np.where(active, acc * F32(-1) + mat[:, i, k], mat[:, i, k])
                akk = mat[:, k, k]
                valid = np.abs(akk) > 0
                if k == 0:  # the whole diagonal is zero (or NaN): a zero matrix is fine
                    stop = active & ~valid
                    zero_below = np.ones(count, dtype=bool)
                    for j in range(n - 1):
                        zero_below &= np.all(mat[:, j + 1:, j] == 0, axis=1)
                    ok = np.where(stop, zero_below, ok)
                    transpositions[stop] = np.arange(n)
                    active &= ~stop
                if remaining > 0:
                    divide = active & valid
                    mat[:, k + 1:, k] = np.where(divide[:, None], mat[:, k + 1:, k] / akk[:, None],
                                                 mat[:, k + 1:, k])
                    ok &= ~(active & ~valid & ~np.all(mat[:, k + 1:, k] == 0, axis=1))
                ok &= ~(active & found_zero & valid)
                found_zero |= active & ~valid
                sign = np.where(~active, sign,
                                np.where(sign == POSITIVE, np.where(akk < 0, INDEFINITE, sign),
                                np.where(sign == NEGATIVE, np.where(akk > 0, INDEFINITE, sign),
                                np.where(sign == ZERO, np.where(akk > 0, POSITIVE,
                                                                np.where(akk < 0, NEGATIVE, sign)),
                                         sign))))
        ok &= (sign == POSITIVE) | (sign == ZERO)  # LDLT::isPositive
        b = rhs.copy()
        for k in range(n):  # P b
            j = transpositions[:, k]
            a, c = b[rows, k].copy(), b[rows, j].copy()
            b[rows, k], b[rows, j] = c, a
        for i in range(n):  # L y = P b, unit diagonal, column by column
            nonzero = b[:, i] != 0
            for s in range(i + 1, n):
                b[:, s] = np.where(nonzero, b[:, s] - b[:, i] * mat[:, s, i], b[:, s])
        diagonal = mat[:, np.arange(n), np.arange(n)]
        b = np.where(np.abs(diagonal) > np.finfo(F32).tiny, b / diagonal, F32(0))  # D^+ y
        for k in range(1, n):  # L^T x = D^+ y, unit diagonal, row by row from the last
            i = n - 1 - k
            b[:, i] = b[:, i] - _sum_in_order([mat[:, i + 1 + t, i] * b[:, i + 1 + t]
                                               for t in range(k)])
        for k in range(n - 1, -1, -1):  # P^T x
            j = transpositions[:, k]
            a, c = b[rows, k].copy(), b[rows, j].copy()
            b[rows, k], b[rows, j] = c, a
        return b.astype(F32), ok

    def _nearest_anchor(self, clusters, targets):
        """nearest_anchor of model.cpp for each row: the anchor of its cluster whose int16 tip
        is nearest the target (clamped, times 2^E, truncated), the first on a tie; -1 where the
        cluster has none."""
        im = self.image
        fixed = _clamp_box(targets * F32(2.0 ** im.tip_exponent), F32(-1048576.0),
                           F32(1048576.0)).astype(np.int64)
        tips = im.anchor_tips.astype(np.int64)
        nearest = np.full(len(targets), -1, dtype=np.int64)
        for k in np.unique(clusters):
            first, end = int(im.anchor_starts[k]), int(im.anchor_starts[k + 1])
            if first == end:
                continue
            rows = np.flatnonzero(clusters == k)
            for chunk in np.array_split(rows, max(1, len(rows) * (end - first) // 2_000_000 + 1)):
                d = fixed[chunk, None, :] - tips[None, first:end, :]
                nearest[chunk] = first + np.argmin((d * d).sum(axis=2), axis=1)
        return nearest

    def _anchor_start(self, clusters, anchors, targets):
        """anchor_start of model.cpp: the anchor's digits plus its local inverse times the tip
        difference, each step held within half the cluster's anchor spacing."""
        im, n = self.image, self.n
        difference = targets - im.anchor_tips[anchors].astype(F32) * F32(2.0 ** -im.tip_exponent)
        gain = im.anchor_gains[anchors].astype(F32) * F32(2.0 ** -im.gain_exponent)
        u = []
        for i in range(n):
            step = _sum3(gain[:, i, 0] * difference[:, 0], gain[:, i, 1] * difference[:, 1],
                         gain[:, i, 2] * difference[:, 2])
            half = im.anchor_steps[clusters, i]
            u.append(im.anchor_digits[anchors, i].astype(F32) + _clamp_box(step, -half, half))
        return u

    def _start(self, cluster, targets, limits):
        """Each row's search in its cluster, as Refinement::start and the candidate loop of
        model.cpp: the order-1 inverse, or where that leaves the box the nearest anchor's Newton
        estimate, clamped to the box."""
        im, n, rows = self.image, self.n, len(targets)
        sg, so = im.scaling[0], im.scaling[1]
        lo, hi = im.lower[cluster].copy(), im.upper[cluster].copy()
        hi = np.where(hi > limits, limits, hi).astype(F32)
        lo = np.where(lo > hi, hi, lo).astype(F32)
        u = self._order1_start(cluster, targets)
        beyond = np.zeros((rows, n), dtype=np.int8)
        for i in range(n):
            beyond[:, i] = np.where(~(u[i] >= lo[:, i]), -1, np.where(u[i] > hi[:, i], 1, 0))
        outside = np.flatnonzero(np.any(beyond != 0, axis=1))
        if outside.size and im.anchor_count:
            anchors = self._nearest_anchor(cluster[outside], targets[outside])
            some = anchors >= 0
            rows_with, anchors = outside[some], anchors[some]
            if rows_with.size:
                start = self._anchor_start(cluster[rows_with], anchors, targets[rows_with])
                u = [ui.copy() for ui in u]
                for i in range(n):
                    u[i][rows_with] = start[i]
        x = np.empty((rows, n), dtype=F32)
        for i in range(n):
            x[:, i] = _clamp_box(u[i], lo[:, i], hi[:, i]) * sg[i] + so[i]
        weights, scale = self._polynomial(cluster)
        m = self._monomials(x)
        r, cost = self._residual(weights, scale, m, targets)
        return {"cluster": cluster, "weights": weights, "scale": scale, "x": x, "m": m, "r": r,
                "cost": cost, "jac": self._jacobian(weights, scale, m), "lo": lo, "hi": hi,
                "x_lo": (lo * sg + so).astype(F32), "x_hi": (hi * sg + so).astype(F32),
                "beyond": beyond, "damping": np.full(rows, INITIAL_DAMPING, dtype=F32),
                "done": np.zeros(rows, dtype=bool)}

    def _iterate(self, st, targets, iterations, rows_mask=None):
        """Refinement::iterate for every row not done (and in rows_mask), in place."""
        n = self.n
        for _ in range(iterations):
            st["done"] |= st["cost"] <= SMALL_COST
            runs = ~st["done"] if rows_mask is None else ~st["done"] & rows_mask
            a_rows = np.flatnonzero(runs)
            if not a_rows.size:
                break
            J, r, x = st["jac"][a_rows], st["r"][a_rows], st["x"][a_rows]
            x_lo, x_hi = st["x_lo"][a_rows], st["x_hi"][a_rows]
            g = self._gradient(J, r)
            free = ~self._pushed_out(x, x_lo, x_hi, g)
            system = np.zeros((len(a_rows), n, n), dtype=F32)
            rhs = np.zeros((len(a_rows), n), dtype=F32)
            for a in range(n):
                for b in range(a + 1):  # the lower triangle of J^T J
                    h = _sum3(J[:, 0, a] * J[:, 0, b], J[:, 1, a] * J[:, 1, b], J[:, 2, a] * J[:, 2, b])
                    system[:, a, b] = np.where(free[:, a] & free[:, b], h, F32(0))
                h = system[:, a, a]
                damped = h + st["damping"][a_rows] * h
                damped = damped + DIAGONAL_FLOOR
                system[:, a, a] = np.where(free[:, a], damped, F32(1))
                rhs[:, a] = np.where(free[:, a], -g[:, a], F32(0))
            with np.errstate(invalid="ignore", divide="ignore"):
                step, ok = self._solve_ldlt(system, rhs)
            trial_x = _clamp_box(x + step, x_lo, x_hi)
            trial_m = self._monomials(trial_x)
            weights, scale = st["weights"][a_rows], st["scale"][a_rows]
            trial_r, trial_cost = self._residual(weights, scale, trial_m, targets[a_rows])
            improved = ok & (trial_cost < st["cost"][a_rows])
            worse = a_rows[~improved]
            st["damping"][worse] = st["damping"][worse] * DAMPING_UP
            st["done"][worse[st["damping"][worse] > MAX_DAMPING]] = True
            better = a_rows[improved]
            previous = st["cost"][better].copy()
            st["x"][better], st["m"][better] = trial_x[improved], trial_m[improved]
            st["r"][better], st["cost"][better] = trial_r[improved], trial_cost[improved]
            st["jac"][better] = self._jacobian(weights[improved], scale[improved], trial_m[improved])
            st["damping"][better] = st["damping"][better] * DAMPING_DOWN
            st["done"][better[previous - st["cost"][better] <= RELATIVE_TOLERANCE * previous]] = True

    def _nearest_cluster(self, x):
        """nearest_cluster of model.cpp: the nearest fixed-point centroid (integers, exact), the
        first on a tie."""
        clipped = _clamp_box(x, F32(-8.0), F32(8.0))
        fixed = (clipped * F32(CENTROID_SCALE)).astype(np.int32).astype(np.int64)  # truncates
        d = fixed[:, None, :] - self.image.centroids.astype(np.int64)[None, :, :]
        return np.argmin((d * d).sum(axis=2), axis=1)

    def _judged_cost(self, st, targets):
        """judged_cost of model.cpp: the solution's cost under the polynomial of the cluster
        whose centroid is nearest it."""
        owner = self._nearest_cluster(st["x"])
        cost = st["cost"].copy()
        other = owner != st["cluster"]
        if other.any():
            weights, scale = self._polynomial(owner[other])
            _, cost[other] = self._residual(weights, scale, st["m"][other], targets[other])
        return cost

    def _inverse_refined(self, targets, limits) -> BoardAnswer:
        im, n, rows = self.image, self.n, len(targets)
        sg, so, ug, uo = (im.scaling[i] for i in range(4))
        if im.select_min:
            candidates = np.broadcast_to(np.arange(im.clusters), (rows, im.clusters))
        else:
            candidates = im.leaves[self.leaf_of(targets)].astype(np.int64)
        with np.errstate(over="ignore", invalid="ignore"):
            # every candidate refined on its own polynomial, then judged by the polynomial of
            # the cluster it lands in; the first best wins
            best, best_cost = None, None
            for c in range(candidates.shape[1]):
                valid = candidates[:, c] != NO_CANDIDATE
                if not valid.any():
                    break
                st = self._start(np.where(valid, candidates[:, c], 0), targets, limits)
                self._iterate(st, targets, im.refine_iterations, valid)
                judged = self._judged_cost(st, targets)
                if best is None:
                    best, best_cost = st, judged
                    continue
                take = valid & (judged < best_cost)
                for key, value in st.items():
                    best[key][take] = value[take]
                best_cost[take] = judged[take]

            x, r, jac = best["x"], best["r"], best["jac"]
            lo, hi, x_lo, x_hi, beyond = best["lo"], best["hi"], best["x_lo"], best["x_hi"], best["beyond"]
            g = self._gradient(jac, r)
            clamped = (((x <= x_lo) & ((g > 0) | (beyond < 0)))
                       | ((x >= x_hi) & ((g < 0) | (beyond > 0)))).any(axis=1)
            u = (x * ug + uo).astype(F32)
            digit_lo, digit_hi = np.ceil(lo), np.floor(hi)
            digit_lo = np.where(digit_lo > digit_hi, digit_hi, digit_lo).astype(F32)
            if self.quantizes:
                digit = np.stack([_clamp_box(np.floor(u), digit_lo, digit_hi),
                                  _clamp_box(np.ceil(u), digit_lo, digit_hi)])
            else:
                rounded = _round_half_away(_clamp_box(u, digit_lo, digit_hi))
                digit = np.stack([rounded, rounded])
            delta = ((digit * sg + so) - x).astype(F32)  # (2, rows, n)
            combinations = 1 << n if self.quantizes else 1
            choice = np.zeros(rows, dtype=np.int64)
            chosen_cost = np.full(rows, np.inf, dtype=F32)
            row_index = np.arange(rows)
            for combination in range(combinations):
                bits = [(combination >> a) & 1 for a in range(n)]
                duplicate = np.zeros(rows, dtype=bool)
                for a in range(n):
                    if bits[a]:
                        duplicate |= digit[1, :, a] == digit[0, :, a]
                rq = np.empty_like(r)
                for j in range(3):  # r + J delta
                    rq[:, j] = r[:, j] + _sum_in_order([jac[:, j, a] * delta[bits[a], row_index, a]
                                                        for a in range(n)])
                cost = self._squared_error(rq)
                take = ~duplicate & ((combination == 0) | (cost < chosen_cost))
                choice[take], chosen_cost[take] = combination, cost[take]
            digits = np.empty((rows, n), dtype=np.uint8)
            for a in range(n):
                side = (choice >> a) & 1
                digits[:, a] = digit[side, row_index, a].astype(np.uint8)
            predicted = np.sqrt(chosen_cost).astype(F32)
        return BoardAnswer(best["cluster"].astype(np.uint8), digits, clamped, predicted)
