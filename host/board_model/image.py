"""The board's model image: build one from a fitted estimator, read one back.

Layout (little-endian, sections 4-byte aligned; `rig/model_image.hpp` is the other half):

    header (64 B)  magic "RGM1" | crc32 of bytes 8.. | length | version 4 | header size 64
                   | model id (16 B) | channels | refine order | clusters | internal nodes
                   | candidates per leaf | refine iterations | flags (1 quantize, 2 select min)
                   | tip exponent E | term count | anchors A | gain exponent G | zeros
    nodes          internal x {int32 threshold key, u16 feature<<14 | left, u16 right}
    leaves         leaves x candidates cluster numbers (0xFF pads), zero-padded to 4 bytes
    gain           K x N x 3 f32   A = W^+ of the cluster's order-1 fit (eq. 2.37), digits per mm
    offset         K x 3 f32       omega, mm
    lower, upper   K x N f32       the cluster's trained input range, digits
    and with refine order >= 1 only:
    scaling        4 x N f32       x = u g + o and u = x ug + uo; every cluster's range maps into
                                   [-1.5, 1.5]
    centroids      K x N i16       the k-means centroids in scaled inputs x, times 4096, zero-padded
                                   to 4 bytes
    exponents      K u8            cluster k's weights are integers times 2^-e_k mm (zero-padded)
    weights        K x T x 3 i32   the refinement polynomial, coefficients folded in, |w| < 2^24:
                                   the model's forward polynomial (order <= 3); above order 3 the
                                   inverse polynomial if its order is <= 3
    anchor starts  (K + 1) u16     cluster k's anchors are start[k] .. start[k+1] - 1 (padded)
    anchor steps   K x N f32       half the spacing of cluster k's anchor grid, digits
    anchors        A records       N u8 digits (zero-padded to even), 3 i16 tip (x 2^-E mm), N x 3
                                   i16 local inverse (x 2^-G digits per mm), padded to 4 bytes

Anchors: a grid of whole digits over each cluster's trained range, at most ANCHOR_SPACING digits
apart (fewer points when the model would exceed MAX_ANCHORS, MAX_CLUSTER_ANCHORS or the image
capacity; none when even the corners would), each with the refinement polynomial's tip there and
the pseudoinverse of its Jacobian there. Where a candidate's order-1 inverse leaves its box the
board starts from its nearest anchor's Newton estimate instead (rig/model.hpp).

The tree's thresholds become the order-preserving int32 keys of the largest float32 not above
scikit-learn's float64 threshold: for every float32 x, x <= t64 exactly when key(x) <= key(t32),
so the board's integer walk agrees with `DecisionTreeClassifier.predict` at every boundary.
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

from host import firmware_constants as board
from host.learn.basis import MonomialBasis, coefficients, n_terms

# rig/model_image.hpp's format (host/firmware_constants.py is generated from it)
MAGIC = board.MODEL_IMAGE_MAGIC  # "RGM1"
# 2: centroids; 3: the weights are the forward polynomial; 4: fixed point, anchors
FORMAT_VERSION = board.MODEL_IMAGE_VERSION
HEADER_SIZE = board.MODEL_IMAGE_HEADER_SIZE
FLAG_QUANTIZE = board.FLAG_QUANTIZE
FLAG_SELECT_MIN = board.FLAG_SELECT_MIN
NO_CANDIDATE = board.NO_CANDIDATE
CENTROID_SCALE = board.CENTROID_SCALE  # fixed-point centroids
MONOMIAL_SHIFT = board.MONOMIAL_SHIFT   # scaled inputs and monomials in Q28
MAX_SCALED_INPUT = board.MAX_SCALED_INPUT
WEIGHT_LIMIT = board.WEIGHT_LIMIT  # |fixed-point weight| < this
MAX_WEIGHT_EXPONENT = board.MAX_WEIGHT_EXPONENT
MAX_ANCHOR_EXPONENT = board.MAX_ANCHOR_EXPONENT
ANCHOR_SPACING = 12.0     # digits between neighbouring anchors, at most (grids cost more)
ANCHOR_SPACINGS = (ANCHOR_SPACING, 16.0, 24.0, 32.0, 48.0, 64.0, 96.0, 128.0, 256.0)  # in turn
MAX_ANCHORS = 4096
MAX_CLUSTER_ANCHORS = board.MAX_CLUSTER_ANCHORS  # bounds the board's nearest-anchor search
MAX_LOCAL_GAIN = 64.0     # digits per mm: a steeper local inverse is clipped (its step is held anyway)
LEFT_IS_NEXT = board.TREE_NODE_LEFT_IS_NEXT
RIGHT_LEAF = board.TREE_NODE_RIGHT_LEAF
_HEADER = struct.Struct("<IIIHH16sBBHHBBBBHHB17x")
assert _HEADER.size == HEADER_SIZE
NODE_DTYPE = np.dtype([("key", "<i4"), ("left_feature", "<u2"), ("right", "<u2")])


class ExportError(ValueError):
    """A model the board cannot run; the message says which limit and what the model needs."""


@dataclass(frozen=True)
class BoardLimits:
    """What the firmware holds (rig/config.hpp, rig/model_image.hpp, through
    host/firmware_constants.py); smaller values describe a smaller board in tests."""

    channels: int = board.MAX_CHANNELS                 # TLC5628 outputs
    clusters: int = board.MAX_MODEL_CLUSTERS           # cluster numbers are bytes
    refine_order: int = board.MAX_REFINE_ORDER         # refines on polynomials up to this order
    candidates: int = board.MAX_CANDIDATES             # clusters per tree leaf
    iterations: int = board.MAX_REFINE_ITERATIONS      # refinement iterations
    leaves: int = board.MAX_TREE_LEAVES                # leaf indices 0..0x3FFE
    capacity: int = board.MODEL_CAPACITY               # bytes of a model slot: the largest upload
    quantize_channels: int = board.MAX_QUANTIZE_CHANNELS  # 2^N floor/ceil neighbours up to N


@dataclass
class ModelImage:
    """A model image and its sections as numpy arrays (what the board reads)."""

    data: bytes
    model_id: bytes
    channels: int
    refine_order: int
    clusters: int
    candidates: int
    refine_iterations: int
    flags: int
    nodes: np.ndarray            # NODE_DTYPE, (internal,)
    leaves: np.ndarray           # uint8 (n_leaves, candidates)
    gain: np.ndarray             # float32 (K, N, 3)
    offset: np.ndarray           # float32 (K, 3)
    lower: np.ndarray            # float32 (K, N)
    upper: np.ndarray            # float32 (K, N)
    scaling: np.ndarray | None   # float32 (4, N): gain, offset, unscale gain, unscale offset
    centroids: np.ndarray | None  # int16 (K, N), scaled inputs x CENTROID_SCALE
    weight_exponents: np.ndarray | None  # uint8 (K,)
    weights: np.ndarray | None   # int32 (K, T, 3): times 2^-exponent mm
    anchor_starts: np.ndarray | None  # uint16 (K + 1,)
    anchor_steps: np.ndarray | None   # float32 (K, N), digits
    anchor_digits: np.ndarray | None  # uint8 (A, N)
    anchor_tips: np.ndarray | None    # int16 (A, 3): times 2^-tip_exponent mm
    anchor_gains: np.ndarray | None   # int16 (A, N, 3): times 2^-gain_exponent digits per mm
    tip_exponent: int = 0
    gain_exponent: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def weights_mm(self) -> np.ndarray | None:
        """The refinement polynomial's weights in mm (K, T, 3), float64."""
        if self.weights is None:
            return None
        return self.weights * np.ldexp(1.0, -self.weight_exponents.astype(int))[:, None, None]

    @property
    def anchor_count(self) -> int:
        return 0 if self.anchor_digits is None else len(self.anchor_digits)

    @property
    def internal_count(self) -> int:
        return len(self.nodes)

    @property
    def tree_node_count(self) -> int:
        return 2 * len(self.nodes) + 1

    @property
    def quantize(self) -> bool:
        return bool(self.flags & FLAG_QUANTIZE)

    @property
    def select_min(self) -> bool:
        return bool(self.flags & FLAG_SELECT_MIN)

    def part_sizes(self) -> dict[str, int]:
        """Bytes per part of the image (header, tree nodes, leaves, per-cluster tables)."""
        sizes = {"header": HEADER_SIZE, "tree nodes": self.nodes.nbytes,
                 "leaf candidates": _aligned4(self.leaves.size),
                 "order-1 inverse": self.gain.nbytes + self.offset.nbytes,
                 "input bounds": self.lower.nbytes + self.upper.nbytes}
        if self.weights is not None:
            sizes["scaling"] = self.scaling.nbytes
            sizes["centroids"] = _aligned4(self.centroids.nbytes)
            sizes["refinement polynomial"] = _aligned4(self.clusters) + self.weights.nbytes
            sizes["anchors"] = (_aligned4(self.anchor_starts.nbytes) + self.anchor_steps.nbytes
                                + _aligned4(self.anchor_count * anchor_record_size(self.channels)))
        return sizes


def anchor_record_size(channels: int) -> int:
    """Bytes of one anchor record (rig::ModelTables::anchor_record_size_for)."""
    return ((channels + 1) & ~1) + 6 + 6 * channels


def _aligned4(n: int) -> int:
    return (n + 3) & ~3


def float32_floor(value: float) -> np.float32:
    """The largest float32 not above the float64 `value`."""
    t32 = np.float32(value)
    if float(t32) > value:
        t32 = np.nextafter(t32, np.float32(-np.inf))
    return t32


def float_order_key(values) -> np.ndarray:
    """Order-preserving int32 key of float32 values; mirrors rig::float_order_key (C++)."""
    bits = np.asarray(values, dtype=np.float32).view(np.uint32).astype(np.int64)
    magnitude = bits & 0x7FFFFFFF
    return np.where(bits >> 31 == 1, -magnitude, magnitude).astype(np.int32)


def _preorder(left, right):
    stack, order = [0], []
    while stack:
        node = stack.pop()
        order.append(node)
        if left[node] != -1:
            stack.append(int(right[node]))
            stack.append(int(left[node]))
    return order


def flatten_tree(tree, n_clusters: int, n_candidates: int, limits: BoardLimits):
    """(nodes, leaves) of the image from a fitted `host.learn.FlatTree`."""
    left, right = np.asarray(tree.children_left), np.asarray(tree.children_right)
    order = _preorder(left, right)
    internal = [n for n in order if left[n] != -1]
    leaf_nodes = [n for n in order if left[n] == -1]
    if len(leaf_nodes) > limits.leaves:
        raise ExportError(f"the tree has {len(leaf_nodes)} leaves; the board holds at most "
                          f"{limits.leaves} (prune harder or use fewer clusters)")
    node_index = {n: i for i, n in enumerate(internal)}
    leaf_index = {n: i for i, n in enumerate(leaf_nodes)}
    nodes = np.zeros(len(internal), dtype=NODE_DTYPE)
    for i, n in enumerate(internal):
        feature = int(tree.feature[n])
        if not 0 <= feature <= 2:
            raise ExportError(f"tree node {n} splits on feature {feature}; the board's tree takes "
                              "x, y, z of one tracked point")
        lchild, rchild = int(left[n]), int(right[n])
        if left[lchild] == -1:
            left_code = leaf_index[lchild]
        elif node_index[lchild] == i + 1:
            left_code = LEFT_IS_NEXT
        else:
            raise ExportError("tree: not in preorder (a left child is not the next node)")
        right_code = (RIGHT_LEAF | leaf_index[rchild]) if left[rchild] == -1 else node_index[rchild]
        nodes[i] = (float_order_key(float32_floor(float(tree.threshold[n]))), (feature << 14) | left_code,
                    right_code)
    ranked = getattr(tree, "leaf_candidates", None)
    leaves = np.full((len(leaf_nodes), n_candidates), NO_CANDIDATE, dtype=np.uint8)
    for j, n in enumerate(leaf_nodes):
        row = [int(tree.leaf_class[n])]
        if ranked is not None:
            row += [int(c) for c in ranked[n] if c >= 0 and int(c) not in row]
        row = row[:n_candidates]
        if max(row) >= n_clusters:
            raise ExportError(f"tree leaf {n} names cluster {max(row)} of {n_clusters}")
        leaves[j, :len(row)] = row
    return nodes, leaves


def build_image(estimator, model_id, limits: BoardLimits = BoardLimits()) -> ModelImage:
    """The board image of a fitted `host.learn.LocalPolynomialKinematics`.

    `model_id`: the host model file's id (32 hex characters or 16 bytes). What the board will
    evaluate and what of the host model it leaves out is listed in the result's `notes`.
    Raises ExportError naming the limit when the board cannot run the model.
    """
    model_id = bytes.fromhex(model_id) if isinstance(model_id, str) else bytes(model_id)
    if len(model_id) != 16:
        raise ExportError(f"model id must be 16 bytes, got {len(model_id)}")
    n_inputs, n_points = int(estimator.n_inputs_), int(estimator.n_points_)
    if n_inputs > limits.channels:
        raise ExportError(f"the model has {n_inputs} actuator inputs; the board drives at most "
                          f"{limits.channels} DAC channels")
    if n_points != 1:
        raise ExportError(f"the model tracks {n_points} points; the board's tree takes the x, y, z "
                          "of one tracked point")
    clusters = estimator.clusters_
    n_clusters = len(clusters)
    if n_clusters > limits.clusters:
        raise ExportError(f"the model has {n_clusters} clusters; the board holds at most "
                          f"{limits.clusters}")
    params = estimator.get_params()
    n_candidates = int(params.get("n_candidates", 1))
    iterations = int(params.get("refine_iterations", 4))
    quantize = bool(params.get("quantize", False))
    select_min = params.get("select") == "min"
    if not 1 <= n_candidates <= limits.candidates:
        raise ExportError(f"n_candidates {n_candidates}: the board tries 1..{limits.candidates} "
                          "clusters per leaf")
    if not 0 <= iterations <= limits.iterations:
        raise ExportError(f"refine_iterations {iterations}: the board runs at most "
                          f"{limits.iterations}")
    ik_order = int(estimator.ik_order_)
    # The board refines and judges on the forward polynomial, as the host's refinement and its
    # forward model do; only a forward order above the board's falls back to the inverse one.
    order = int(estimator.order)
    if order <= limits.refine_order:
        refine_order, polynomial = order, "forward"
    elif ik_order <= limits.refine_order:
        refine_order, polynomial = ik_order, "inverse"
    else:
        refine_order, polynomial = 0, None

    lower = np.array([c.input_min for c in clusters], dtype=np.float64)
    upper = np.array([c.input_max for c in clusters], dtype=np.float64)
    if lower.min() < 0 or upper.max() > 255:
        raise ExportError(f"trained inputs span {lower.min():g}..{upper.max():g}; the board's inputs "
                          "are valve digits 0..255")
    gain = np.array([c.pinv_matrix for c in clusters], dtype=np.float32)
    offset = np.array([c.pinv_offset for c in clusters], dtype=np.float32)
    nodes, leaves = flatten_tree(estimator.tree_, n_clusters, n_candidates, limits)

    flags = (FLAG_QUANTIZE if quantize and refine_order else 0) | (
        FLAG_SELECT_MIN if select_min and refine_order else 0)
    for name, array in (("gain", gain), ("offset", offset)):
        if not np.all(np.isfinite(array)):
            raise ExportError(f"the model's {name} holds non-finite values in float32")
    body = [nodes.tobytes(), leaves.tobytes() + bytes(_aligned4(leaves.size) - leaves.size),
            gain.tobytes(), offset.tobytes(), lower.astype("<f4").tobytes(),
            upper.astype("<f4").tobytes()]
    terms, tip_exponent, gain_exponent, anchor_total = 0, 0, 0, 0
    if refine_order:
        scale = estimator.scaling_
        span = scale.input_max - scale.input_min
        centre = 0.5 * (scale.input_max + scale.input_min)
        scaling = np.array([scale.gain, scale.offset, 0.5 * span, centre], dtype=np.float32)
        if not np.all(np.isfinite(scaling)):
            raise ExportError("the model's input scaling holds non-finite values in float32")
        _check_scaled_ranges(scaling, lower, upper)
        centroids = np.round(np.clip(estimator.centroids_, -8, 8) * CENTROID_SCALE).astype("<i2")
        basis = MonomialBasis(n_inputs, refine_order)
        polynomials = [np.asarray(c.forward_weights if polynomial == "forward" else c.inverse_weights,
                                  dtype=float) for c in clusters]
        folded = coefficients(n_inputs, refine_order)[:, None]
        exponents, weights = _fixed_point_weights([w * folded for w in polynomials])
        terms = n_terms(n_inputs, refine_order)
        body += [scaling.astype("<f4").tobytes(),
                 centroids.tobytes() + bytes(_aligned4(centroids.nbytes) - centroids.nbytes),
                 exponents.tobytes() + bytes(_aligned4(n_clusters) - n_clusters),
                 weights.astype("<i4").tobytes()]
        # anchors only where iterations follow: an order-1 polynomial's inverse is the
        # pseudoinverse itself, clamped (as the host's inverse does)
        budget = limits.capacity - HEADER_SIZE - sum(len(part) for part in body)
        anchors = (_anchors(basis, polynomials, scale, lower, upper, budget) if refine_order > 1
                   else _Anchors.none(n_clusters, n_inputs))
        tip_exponent, gain_exponent, anchor_total = anchors.tip_exponent, anchors.gain_exponent, \
            len(anchors.digits)
        body += [anchors.starts.astype("<u2").tobytes()
                 + bytes(_aligned4(anchors.starts.nbytes) - anchors.starts.nbytes),
                 anchors.steps.astype("<f4").tobytes(), anchors.records()]
    if refine_order == 1:
        iterations = 0
    header_fields = [MAGIC, 0, 0, FORMAT_VERSION, HEADER_SIZE, model_id, n_inputs, refine_order,
                     n_clusters, len(nodes), n_candidates, iterations if refine_order else 0,
                     flags, tip_exponent, terms, anchor_total, gain_exponent]
    length = HEADER_SIZE + sum(len(part) for part in body)
    if length > limits.capacity:
        raise ExportError(f"the model image is {length} bytes; the board holds at most "
                          f"{limits.capacity} (use fewer clusters, a lower --ik-order or a "
                          "smaller tree)")
    header_fields[2] = length
    unsigned = _HEADER.pack(*header_fields) + b"".join(body)
    crc = zlib.crc32(unsigned[8:])
    data = unsigned[:4] + struct.pack("<I", crc) + unsigned[8:]
    image = read_image(data)
    image.notes = _notes(estimator, image, limits)
    return image


def _check_scaled_ranges(scaling, lower, upper):
    """Every cluster's range, scaled in float32 as the board scales it, inside +-1.5 (the integer
    polynomial's range): always so for the host's own scaling, which maps the trained range onto
    [-1, 1]."""
    g, o = scaling[0], scaling[1]
    low = lower.astype(np.float32) * g + o
    high = upper.astype(np.float32) * g + o
    if not (np.all(low >= -MAX_SCALED_INPUT) and np.all(high <= MAX_SCALED_INPUT)):
        raise ExportError("the model's input scaling maps a cluster's range outside "
                          f"[-{MAX_SCALED_INPUT}, {MAX_SCALED_INPUT}], which the board's "
                          "fixed-point polynomial does not hold")


def _fixed_point_weights(folded):
    """(exponents (K,) uint8, weights (K, T, 3) int32): w ~ integer x 2^-e, |integer| < 2^24."""
    exponents = np.empty(len(folded), dtype=np.uint8)
    weights = np.empty((len(folded),) + folded[0].shape, dtype=np.int32)
    for k, w in enumerate(folded):
        if not np.all(np.isfinite(w)):
            raise ExportError("the model's weights hold non-finite values")
        largest = float(np.abs(w).max())
        e = MAX_WEIGHT_EXPONENT if largest == 0 else int(np.floor(np.log2((WEIGHT_LIMIT - 1) / largest)))
        if e < 0:
            raise ExportError(f"cluster {k}'s polynomial has a weight of {largest:g} mm; the "
                              f"board's fixed-point weights hold less than {WEIGHT_LIMIT:g} mm")
        e = min(e, MAX_WEIGHT_EXPONENT)
        exponents[k] = e
        weights[k] = np.round(np.ldexp(w, e)).astype(np.int32)
    return exponents, weights


@dataclass
class _Anchors:
    starts: np.ndarray   # (K + 1,) uint16
    steps: np.ndarray    # (K, N) float32
    digits: np.ndarray   # (A, N) uint8
    tips: np.ndarray     # (A, 3) int16
    gains: np.ndarray    # (A, N, 3) int16
    tip_exponent: int = 0
    gain_exponent: int = 0

    @classmethod
    def none(cls, clusters: int, channels: int) -> "_Anchors":
        return cls(np.zeros(clusters + 1, np.uint16), np.zeros((clusters, channels), np.float32),
                   np.zeros((0, channels), np.uint8), np.zeros((0, 3), np.int16),
                   np.zeros((0, channels, 3), np.int16))

    def records(self) -> bytes:
        count, channels = self.digits.shape
        size = anchor_record_size(channels)
        out = np.zeros((count, size), dtype=np.uint8)
        out[:, :channels] = self.digits
        tip_at = (channels + 1) & ~1
        out[:, tip_at:tip_at + 6] = self.tips.astype("<i2").view(np.uint8).reshape(count, 6)
        out[:, tip_at + 6:] = self.gains.astype("<i2").view(np.uint8).reshape(count, 6 * channels)
        data = out.tobytes()
        return data + bytes(_aligned4(len(data)) - len(data))


def _grid(low, high, spacing):
    """Whole-digit points of [low, high] per channel, at most `spacing` apart, ends included."""
    axes = []
    for lo, hi in zip(low, high):
        count = 1 if hi <= lo else max(2, int(np.ceil((hi - lo) / spacing)) + 1)
        axes.append(np.unique(np.round(np.linspace(lo, hi, count))))
    return axes


def _anchors(basis, polynomials, scale, lower, upper, budget_bytes) -> _Anchors:
    """Each cluster's anchor grid (see the module doc), as dense as the limits allow."""
    clusters, channels = lower.shape
    low, high = np.ceil(lower), np.floor(upper)
    for spacing in ANCHOR_SPACINGS:
        grids = [_grid(low[k], high[k], spacing) for k in range(clusters)]
        sizes = [int(np.prod([len(a) for a in axes])) for axes in grids]
        total = sum(sizes)
        fits = (_aligned4(total * anchor_record_size(channels)) + _aligned4(2 * (clusters + 1))
                + 4 * clusters * channels <= budget_bytes)
        if total <= MAX_ANCHORS and max(sizes) <= MAX_CLUSTER_ANCHORS and fits:
            break
    else:
        return _Anchors.none(clusters, channels)
    digits, tips, gains, steps = [], [], [], np.zeros((clusters, channels))
    for k, axes in enumerate(grids):
        points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, channels)
        values, basis_jacobian = basis.jacobian(scale.scale(points))
        weights = polynomials[k]
        jacobian = np.einsum("ati,tj->aji", basis_jacobian, weights) * scale.gain  # (A, 3, N) per digit
        digits.append(points)
        tips.append(values @ weights)
        gains.append(np.clip(np.linalg.pinv(jacobian), -MAX_LOCAL_GAIN, MAX_LOCAL_GAIN))
        steps[k] = [0.0 if len(a) < 2 else 0.5 * (a[-1] - a[0]) / (len(a) - 1) for a in axes]
    digits, tips, gains = np.vstack(digits), np.vstack(tips), np.vstack(gains)
    largest_tip = max(float(np.abs(tips).max()), 1e-30)
    tip_exponent = int(np.clip(np.floor(np.log2(32767 / largest_tip)), 0, MAX_ANCHOR_EXPONENT))
    largest_gain = max(float(np.abs(gains).max()), 1e-30)
    gain_exponent = int(np.clip(np.floor(np.log2(32767 / largest_gain)), 0, MAX_ANCHOR_EXPONENT))
    quantize = lambda v, e: np.clip(np.round(np.ldexp(v, e)), -32767, 32767).astype(np.int16)  # noqa: E731
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.uint16)
    return _Anchors(starts, steps.astype(np.float32), digits.astype(np.uint8),
                    quantize(tips, tip_exponent), quantize(gains, gain_exponent), tip_exponent,
                    gain_exponent)


def _notes(estimator, image: ModelImage, limits: BoardLimits) -> list[str]:
    """What the board will evaluate, and what of the host model it leaves out."""
    n = image.channels
    order, ik_order = int(estimator.order), int(estimator.ik_order_)
    select = (f"every one of the {image.clusters} clusters" if image.select_min else
              f"up to {image.candidates} candidate cluster(s) from the tree's leaf "
              f"({image.tree_node_count} nodes)")
    notes = [f"board evaluates: {select}, each started at its order-1 inverse (eq. 2.37)"]
    if image.refine_order:
        which = ("forward polynomial (the host's fk, eq. 2.30)" if image.refine_order == order else
                 "inverse polynomial (ik_order, eq. 2.36)")
        if image.refine_order == 1:
            notes.append(f"  on its order-1 {which}: the order-1 inverse is that polynomial's "
                         "own, clamped to the box as the host's inverse does (no iterations), "
                         "judged by the polynomial of the cluster it lands in")
        else:
            anchors = (f"{image.anchor_count} anchors" if image.anchor_count else
                       "no anchors (the grids do not fit the board's limits)")
            notes.append(f"  where that leaves the cluster's box, at its nearest anchor's Newton "
                         f"estimate ({anchors})")
            notes.append(f"  refined ({image.refine_iterations} Levenberg-Marquardt iterations) on "
                         f"its order-{image.refine_order} {which}, judged by the polynomial of the "
                         "cluster it lands in")
        if image.quantize and n <= limits.quantize_channels:
            notes.append(f"  digits: the best of the {2 ** n} floor/ceil neighbours")
        else:
            why = (f"{n} channels > {limits.quantize_channels}" if image.quantize else
                   "quantize is off")
            notes.append(f"  digits: rounded ({why})")
    else:
        notes.append("  digits: the tree's class only, rounded (no refinement polynomial)")
    left_out = []
    if order > limits.refine_order:
        left_out.append(f"the order-{order} forward polynomial (the host's fk): the board refines "
                        f"on polynomials up to order {limits.refine_order}"
                        + ("" if image.refine_order else
                           f", and ik_order {ik_order} is above it too: the order-1 inverse only"))
    if estimator.get_params().get("select") == "min" and not image.select_min:
        left_out.append("minimum-error selection (needs a refinement polynomial)")
    notes += [f"left out: {item}" for item in left_out]
    return notes


def read_image(data: bytes) -> ModelImage:
    """Parse an image (checks magic, version, CRC and section sizes; the board checks more)."""
    data = bytes(data)
    if len(data) < HEADER_SIZE:
        raise ExportError(f"a model image has at least {HEADER_SIZE} bytes, got {len(data)}")
    (magic, crc, length, version, header_size, model_id, channels, order, clusters, internal,
     candidates, iterations, flags, tip_exponent, terms, anchor_total, gain_exponent) = \
        _HEADER.unpack_from(data)
    if magic != MAGIC or version != FORMAT_VERSION or header_size != HEADER_SIZE:
        raise ExportError(f"not a model image of format version {FORMAT_VERSION} (bad magic, "
                          "version or header)")
    if length != len(data) or zlib.crc32(data[8:]) != crc:
        raise ExportError("model image is damaged (length or CRC-32 mismatch)")
    offset = HEADER_SIZE

    def take(dtype, shape):
        nonlocal offset
        count = int(np.prod(shape))
        array = np.frombuffer(data, dtype=dtype, count=count, offset=offset).reshape(shape)
        offset += array.nbytes
        return array

    def align():
        nonlocal offset
        offset = _aligned4(offset)

    nodes = take(NODE_DTYPE, (internal,))
    leaves = take(np.uint8, (internal + 1, candidates))
    align()
    gain = take("<f4", (clusters, channels, 3))
    centre = take("<f4", (clusters, 3))
    lower = take("<f4", (clusters, channels))
    upper = take("<f4", (clusters, channels))
    scaling = centroids = exponents = weights = starts = steps = None
    anchor_digits = anchor_tips = anchor_gains = None
    if order:
        scaling = take("<f4", (4, channels))
        centroids = take("<i2", (clusters, channels))
        align()
        exponents = take(np.uint8, (clusters,))
        align()
        weights = take("<i4", (clusters, terms, 3))
        starts = take("<u2", (clusters + 1,))
        align()
        steps = take("<f4", (clusters, channels))
        size = anchor_record_size(channels)
        records = take(np.uint8, (anchor_total, size))
        align()
        tip_at = (channels + 1) & ~1
        anchor_digits = records[:, :channels].copy()
        anchor_tips = records[:, tip_at:tip_at + 6].copy().view("<i2").reshape(anchor_total, 3)
        anchor_gains = records[:, tip_at + 6:].copy().view("<i2").reshape(anchor_total, channels, 3)
    if offset != length:
        raise ExportError(f"model image sections end at byte {offset}, the header says {length}")
    return ModelImage(data=data, model_id=model_id, channels=channels, refine_order=order,
                      clusters=clusters, candidates=candidates, refine_iterations=iterations,
                      flags=flags, nodes=nodes, leaves=leaves, gain=gain, offset=centre,
                      lower=lower, upper=upper, scaling=scaling, centroids=centroids,
                      weight_exponents=exponents, weights=weights, anchor_starts=starts,
                      anchor_steps=steps, anchor_digits=anchor_digits, anchor_tips=anchor_tips,
                      anchor_gains=anchor_gains, tip_exponent=tip_exponent,
                      gain_exponent=gain_exponent)
