#!/usr/bin/env python3
"""Compile a fitted model into the board's const C++ tables (rig::ModelTables).

Input: a fitted scikit-learn DecisionTreeClassifier over (x, y, z) in mm whose classes are the
cluster numbers 0..K-1, and per cluster the affine inverse of thesis eq. 2.37: gain A = W^+
(N x 3, digits per mm), offset w = omega (3, mm), input bounds lower/upper (N, digits), plus a
16-byte model id. Output: NAME.h / NAME.cpp defining `const rig::ModelTables NAME`.

Exactness: scikit-learn casts X to float32 and tests `x <= threshold` against a float64
threshold. Each threshold is compiled to the largest float32 t32 <= t64, so x <= t64 exactly
when x <= t32 for every float32 x; the tables store the order-preserving integer key of t32
(see rig::float_order_key), and the board compares integers only.

Library use: `tables_source(...)` / `write_tables(...)`. Command line: a joblib file holding a
dict with keys tree, gain, offset, lower, upper, model_id (see --help).
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

LEAF_RIGHT = 0x8000  # TreeNode::kRightLeaf
LEFT_IS_NEXT = 0xFF  # TreeNode::kLeftIsNext
MAX_CLUSTERS = 255
MAX_CHANNELS = 8  # rig::kMaxChannels
MAX_INTERNAL = 0x7FFF  # right indices must stay below the leaf flag


class TableError(ValueError):
    """The model cannot be compiled into board tables (message names the field)."""


def float32_floor(value: float) -> np.float32:
    """The largest float32 not above the float64 `value`."""
    t32 = np.float32(value)
    if np.isnan(t32):
        raise TableError(f"threshold {value!r} is NaN")
    if float(t32) > value:
        t32 = np.nextafter(t32, np.float32(-np.inf))
    return t32


def float_order_key(value) -> np.ndarray:
    """Order-preserving int32 key of float32 values; mirrors rig::float_order_key (C++)."""
    bits = np.asarray(value, dtype=np.float32).view(np.uint32).astype(np.int64)
    magnitude = bits & 0x7FFFFFFF
    return np.where(bits >> 31 == 1, -magnitude, magnitude).astype(np.int32)


def flatten_tree(tree) -> tuple[list[tuple[int, int, int, int]], int, int]:
    """Preorder internal nodes of a fitted DecisionTreeClassifier as (key, right, feature,
    left) rows, plus the root class (used when the tree is one leaf) and sklearn's node count."""
    if not hasattr(tree, "tree_"):
        raise TableError("tree: not a fitted DecisionTreeClassifier (no tree_)")
    if getattr(tree, "n_features_in_", None) != 3:
        raise TableError(f"tree: expects 3 input features (x, y, z), has {tree.n_features_in_}")
    classes = np.asarray(tree.classes_)
    if classes.ndim != 1 or not np.issubdtype(classes.dtype, np.integer):
        raise TableError("tree: classes_ must be integer cluster numbers (single output)")
    if classes.min() < 0 or classes.max() >= MAX_CLUSTERS:
        raise TableError(f"tree: cluster numbers must lie in 0..{MAX_CLUSTERS - 1}")
    t = tree.tree_
    left, right = t.children_left, t.children_right
    leaf_class = classes[np.argmax(t.value[:, 0, :], axis=1)]  # what predict() returns

    def is_leaf(node: int) -> bool:
        return left[node] == -1

    internal = [n for n in _preorder(left, right) if not is_leaf(n)]
    if len(internal) > MAX_INTERNAL:
        raise TableError(f"tree: {len(internal)} internal nodes, at most {MAX_INTERNAL}")
    index = {node: i for i, node in enumerate(internal)}
    rows = []
    for i, node in enumerate(internal):
        key = int(float_order_key(float32_floor(float(t.threshold[node]))))
        lchild, rchild = int(left[node]), int(right[node])
        if is_leaf(lchild):
            left_code = int(leaf_class[lchild])
        else:
            if index[lchild] != i + 1:
                raise TableError("tree: preorder broken (left child is not the next node)")
            left_code = LEFT_IS_NEXT
        right_code = LEAF_RIGHT | int(leaf_class[rchild]) if is_leaf(rchild) else index[rchild]
        feature = int(t.feature[node])
        if not 0 <= feature <= 2:
            raise TableError(f"tree: node {node} splits on feature {feature}, expected 0..2")
        rows.append((key, right_code, feature, left_code))
    return rows, int(leaf_class[0]), int(t.node_count)


def _preorder(left, right):
    stack, order = [0], []
    while stack:
        node = stack.pop()
        order.append(node)
        if left[node] != -1:
            stack.append(int(right[node]))
            stack.append(int(left[node]))
    return order


def _checked(name: str, array, shape: tuple[int, ...]) -> np.ndarray:
    array = np.asarray(array, dtype=np.float64)
    if array.shape != shape:
        raise TableError(f"{name}: shape {array.shape}, expected {shape}")
    if not np.all(np.isfinite(array)):
        raise TableError(f"{name}: contains a non-finite value")
    return array.astype(np.float32)


def _floats(values: np.ndarray, per_line: int) -> str:
    items = [f"{float(v)!r}f".replace("inf", "INFINITY") for v in values.ravel()]
    lines = [", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line)]
    return ",\n".join("    " + line for line in lines)


def tables_source(tree, gain, offset, lower, upper, model_id: bytes, name: str,
                  provenance: str = "") -> tuple[str, str]:
    """Header and source text for `const rig::ModelTables <name>`."""
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise TableError(f"name: {name!r} is not a C++ identifier")
    if not isinstance(model_id, (bytes, bytearray)) or len(model_id) != 16:
        raise TableError("model_id: must be exactly 16 bytes")
    gain = np.asarray(gain)
    if gain.ndim != 3 or gain.shape[2] != 3:
        raise TableError(f"gain: shape {gain.shape}, expected (clusters, channels, 3)")
    clusters, channels = gain.shape[0], gain.shape[1]
    if not 1 <= channels <= MAX_CHANNELS:
        raise TableError(f"gain: {channels} channels, expected 1..{MAX_CHANNELS}")
    if not 1 <= clusters <= MAX_CLUSTERS:
        raise TableError(f"gain: {clusters} clusters, expected 1..{MAX_CLUSTERS}")
    gain = _checked("gain", gain, (clusters, channels, 3))
    offset = _checked("offset", offset, (clusters, 3))
    lower = _checked("lower", lower, (clusters, channels))
    upper = _checked("upper", upper, (clusters, channels))
    if np.any(lower < 0) or np.any(upper > 255) or np.any(lower > upper):
        raise TableError("lower/upper: bounds must satisfy 0 <= lower <= upper <= 255")
    rows, root_class, node_count = flatten_tree(tree)
    if max([root_class] + [r[3] for r in rows if r[3] != LEFT_IS_NEXT]
           + [r[1] & 0x7FFF for r in rows if r[1] & LEAF_RIGHT]) >= clusters:
        raise TableError(f"tree: predicts a cluster number >= {clusters} (tables have {clusters})")

    guard = f"RIG_MODEL_{name.upper()}_H"
    notice = ("// GENERATED by firmware/model/generate_tables.py - do not edit by hand;\n"
              "// regenerate from the model instead.\n")
    if provenance:
        notice += "".join(f"// {line}\n" for line in provenance.splitlines())
    id_hex = model_id.hex()
    header = (f"{notice}#ifndef {guard}\n#define {guard}\n\n#include \"rig/model.hpp\"\n\n"
              f"namespace rig {{\n\n// model id {id_hex}: {clusters} clusters, {channels} channels, "
              f"{node_count} tree nodes\nextern const ModelTables {name};\n\n}}  // namespace rig\n\n"
              f"#endif  // {guard}\n")
    node_lines = ",\n".join(
        f"    {{{key}, 0x{right:04X}u, {feature}, 0x{left:02X}u}}"
        for key, right, feature, left in rows)
    id_bytes = ", ".join(f"0x{b:02X}" for b in model_id)
    nodes_ref = f"{name}_nodes" if rows else "nullptr"
    source = (
        f"{notice}#include \"{name}.h\"\n\nnamespace rig {{\n\nnamespace {{\n\n"
        f"const uint8_t {name}_id[16] = {{{id_bytes}}};\n\n"
        + (f"// {{threshold key, right, feature, left}}, preorder, internal nodes only\n"
           f"const TreeNode {name}_nodes[{len(rows)}] = {{\n{node_lines}\n}};\n\n" if rows else "")
        + f"const float {name}_gain[{clusters * channels * 3}] = {{\n{_floats(gain, 3)}\n}};\n\n"
        f"const float {name}_offset[{clusters * 3}] = {{\n{_floats(offset, 3)}\n}};\n\n"
        f"const float {name}_lower[{clusters * channels}] = {{\n{_floats(lower, channels)}\n}};\n\n"
        f"const float {name}_upper[{clusters * channels}] = {{\n{_floats(upper, channels)}\n}};\n\n"
        f"}}  // namespace\n\n"
        f"const ModelTables {name} = {{\n"
        f"    {name}_id, {channels}, {clusters}, {node_count}, {len(rows)}, {root_class},\n"
        f"    {nodes_ref}, {name}_gain, {name}_offset, {name}_lower, {name}_upper,\n}};\n\n"
        f"}}  // namespace rig\n")
    return header, source


def write_tables(out_dir, name: str, *args, **kwargs) -> tuple[Path, Path]:
    """Write NAME.h and NAME.cpp into out_dir; arguments as tables_source."""
    header, source = tables_source(*args, name=name, **kwargs)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = out_dir / f"{name}.h", out_dir / f"{name}.cpp"
    paths[0].write_text(header)
    paths[1].write_text(source)
    return paths


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", type=Path,
                        help="joblib file: dict with tree (fitted DecisionTreeClassifier), gain "
                             "(K,N,3), offset (K,3), lower (K,N), upper (K,N), model_id (16 bytes)")
    parser.add_argument("--name", required=True, help="C++ name of the tables (and file stem)")
    parser.add_argument("--out-dir", type=Path, required=True, help="where NAME.h/.cpp go")
    args = parser.parse_args(argv)
    import joblib
    try:
        model = joblib.load(args.model)
    except Exception as error:  # any unreadable file: report, no traceback
        print(f"error: {args.model}: cannot load ({error})", file=sys.stderr)
        return 2
    missing = [k for k in ("tree", "gain", "offset", "lower", "upper", "model_id")
               if not isinstance(model, dict) or k not in model]
    if missing:
        print(f"error: {args.model}: missing field(s) {', '.join(missing)}", file=sys.stderr)
        return 2
    try:
        paths = write_tables(args.out_dir, args.name, model["tree"], model["gain"],
                             model["offset"], model["lower"], model["upper"],
                             bytes(model["model_id"]), provenance=f"from {args.model.name}")
    except TableError as error:
        print(f"error: {args.model}: {error}", file=sys.stderr)
        return 2
    print(f"wrote {paths[0]} and {paths[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
