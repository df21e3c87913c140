"""The model file: one versioned JSON document holding a fitted LocalPolynomialKinematics.

Layout::

    {"format": "softarm-local-polynomial-kinematics", "version": 1,
     "model_id": "<32 hex chars>",
     "model": {...everything needed to predict and invert...},
     "metadata": {...training record: data file, sha256, seed, params, errors, versions, date...}}

The model id is the first 16 bytes (32 hex chars) of the sha256 of the canonical JSON of "model"
(sorted keys, no spaces); the firmware carries those 16 bytes to say which model it runs. Metadata
is not hashed: retraining the same data with the same seed gives the same id. Floats are written by
Python's repr (shortest text that reads back to the same double), so a reloaded model predicts
bit-identically.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import platform
from pathlib import Path

import numpy as np

from host.learn.estimator import LocalPolynomialKinematics
from host.learn.local_model import LocalModel
from host.learn.tree import FlatTree

FORMAT_NAME = "softarm-local-polynomial-kinematics"
FORMAT_VERSION = 1
MODEL_ID_BYTES = 16

_PARAMS = ("n_clusters", "order", "ik_order", "select", "neighbourhood", "ik_solver", "random_state")
_CLUSTER_ARRAYS = ("input_min", "input_max", "output_min", "output_max", "forward_weights",
                   "inverse_weights", "pinv_matrix", "pinv_offset")
_TREE_ARRAYS = ("children_left", "children_right", "feature", "threshold", "leaf_class")


class ModelFileError(ValueError):
    """A model file that cannot be used; the message names the file and the problem."""


def canonical_json(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def model_id_of(content: dict) -> str:
    return hashlib.sha256(canonical_json(content).encode("utf-8")).hexdigest()[: 2 * MODEL_ID_BYTES]


def file_sha256(path) -> str:
    """sha256 of a file's bytes (for the training data record in the metadata)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _library_versions() -> dict:
    import scipy
    import sklearn

    return {"python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "scikit-learn": sklearn.__version__}


def model_content(estimator: LocalPolynomialKinematics) -> dict:
    """The hashed part of the file: parameters, scaling, clusters, tree."""
    if not hasattr(estimator, "clusters_"):
        raise ValueError("the estimator is not fitted; call fit before saving")
    params = estimator.get_params()
    random_state = params["random_state"]
    if random_state is not None and not isinstance(random_state, (int, np.integer)):
        raise ValueError("only an integer or None random_state can be stored in a model file")
    tree = estimator.tree_
    return {
        "params": {name: (int(params[name]) if isinstance(params[name], np.integer) else params[name])
                   for name in _PARAMS},
        "n_inputs": int(estimator.n_inputs_),
        "n_points": int(estimator.n_points_),
        "ik_order": int(estimator.ik_order_),
        "k_min": int(estimator.k_min_),
        "input_min": estimator.input_min_.tolist(),
        "input_max": estimator.input_max_.tolist(),
        "centroids": estimator.centroids_.tolist(),
        "clusters": [dict({name: getattr(c, name).tolist() for name in _CLUSTER_ARRAYS},
                          n_samples=int(c.n_samples)) for c in estimator.clusters_],
        "tree": dict({name: getattr(tree, name).tolist() for name in _TREE_ARRAYS},
                     ccp_alpha=float(tree.ccp_alpha)),
    }


def save_model(estimator: LocalPolynomialKinematics, path, metadata: dict | None = None) -> str:
    """Write the model file; returns the model id (32 hex chars).

    `metadata` is the caller's training record, merged over the automatic params, library
    versions and UTC date; by convention: data_file, data_sha256 (`file_sha256`), seed and
    validation errors in mm. Values must be JSON-serialisable (numpy scalars/arrays are converted).
    """
    content = model_content(estimator)
    model_id = model_id_of(content)
    record = {"params": content["params"], "library_versions": _library_versions(),
              "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
    record.update(metadata or {})
    document = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "model_id": model_id,
                "model": content, "metadata": record}
    try:
        text = json.dumps(document, indent=1, allow_nan=False, default=_json_default)
    except ValueError as error:
        raise ValueError(f"cannot store the model: {error}") from None
    Path(path).write_text(text + "\n", encoding="utf-8")
    return model_id


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"metadata value of type {type(value).__name__} cannot be stored")


def read_model_document(path) -> dict:
    """Parse and verify a model file (format, version, hash); returns the JSON document."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelFileError(f"{path}: model file not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ModelFileError(f"{path}: cannot read model file ({error})") from None
    if not text.strip():
        raise ModelFileError(f"{path}: empty model file")
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        hint = "truncated" if error.pos >= len(text.rstrip()) - 1 else "corrupt"
        raise ModelFileError(f"{path}: {hint} model file, invalid JSON at line {error.lineno} "
                             f"column {error.colno}: {error.msg}") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT_NAME:
        raise ModelFileError(f"{path}: not a model file (format is not {FORMAT_NAME!r})")
    version = document.get("version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise ModelFileError(f"{path}: model file version is missing or not an integer")
    if version > FORMAT_VERSION:
        raise ModelFileError(f"{path}: model file version {version} is newer than this program "
                             f"reads (up to {FORMAT_VERSION}); update the host software")
    if version < 1:
        raise ModelFileError(f"{path}: invalid model file version {version}")
    content = document.get("model")
    if not isinstance(content, dict):
        raise ModelFileError(f"{path}: model file has no 'model' section")
    stored_id = document.get("model_id")
    actual_id = model_id_of(content)
    if stored_id != actual_id:
        raise ModelFileError(f"{path}: model content does not match its id (stored {stored_id}, "
                             f"computed {actual_id}); the file was modified or damaged")
    return document


def _array(section: dict, name: str, shape, dtype, where: str, path) -> np.ndarray:
    try:
        value = np.ascontiguousarray(np.array(section[name], dtype=dtype))
    except KeyError:
        raise ModelFileError(f"{path}: {where} is missing '{name}'") from None
    except (TypeError, ValueError):
        raise ModelFileError(f"{path}: {where} '{name}' is not a numeric array") from None
    if shape is not None and value.shape != tuple(shape):
        raise ModelFileError(f"{path}: {where} '{name}' has shape {value.shape}, expected {tuple(shape)}")
    return value


def load_model(path):
    """Read a model file; returns (fitted estimator ready for predict/inverse, metadata)."""
    document = read_model_document(path)
    try:
        estimator = _estimator_from_content(document["model"], path)
    except ModelFileError:
        raise
    except (KeyError, TypeError, AttributeError, ValueError, IndexError) as error:
        raise ModelFileError(f"{path}: invalid model section ({type(error).__name__}: {error})") from None
    return estimator, document.get("metadata", {})


def _estimator_from_content(content: dict, path) -> LocalPolynomialKinematics:
    from host.learn.basis import n_terms

    estimator = LocalPolynomialKinematics(**content["params"])
    n_inputs, n_points = int(content["n_inputs"]), int(content["n_points"])
    ik_order = int(content["ik_order"])
    estimator._validate_params()
    clusters_raw, tree_raw = content["clusters"], content["tree"]
    n_out = 3 * n_points
    n_forward, n_inverse = n_terms(n_inputs, estimator.order), n_terms(n_inputs, ik_order)
    estimator.n_inputs_, estimator.n_points_, estimator.ik_order_ = n_inputs, n_points, ik_order
    estimator.n_features_in_ = n_inputs
    estimator.k_min_ = int(content.get("k_min", 0))
    estimator.input_min_ = _array(content, "input_min", (n_inputs,), float, "model", path)
    estimator.input_max_ = _array(content, "input_max", (n_inputs,), float, "model", path)
    n_clusters = len(clusters_raw)
    estimator.centroids_ = _array(content, "centroids", (n_clusters, n_inputs), float, "model", path)
    shapes = {"input_min": (n_inputs,), "input_max": (n_inputs,), "output_min": (n_out,),
              "output_max": (n_out,), "forward_weights": (n_forward, n_out),
              "inverse_weights": (n_inverse, n_out), "pinv_matrix": (n_inputs, n_out),
              "pinv_offset": (n_out,)}
    clusters = []
    for k, raw in enumerate(clusters_raw):
        where = f"cluster {k}"
        arrays = {name: _array(raw, name, shapes[name], float, where, path) for name in _CLUSTER_ARRAYS}
        clusters.append(LocalModel(**arrays, n_samples=int(raw.get("n_samples", 0))))
    if content["ik_order"] == estimator.order:  # same object as at fit time (one weight table)
        for cluster in clusters:
            cluster.inverse_weights = cluster.forward_weights
    estimator.clusters_ = clusters
    n_nodes = len(tree_raw.get("children_left", []))
    tree_arrays = {name: _array(tree_raw, name, (n_nodes,), float if name == "threshold" else np.int64,
                                "tree", path) for name in _TREE_ARRAYS}
    tree = FlatTree(**tree_arrays, ccp_alpha=float(tree_raw.get("ccp_alpha", 0.0)))
    inner = tree.children_left >= 0
    node = np.arange(n_nodes)
    if n_nodes == 0 or tree.leaf_class.min() < 0 or tree.leaf_class.max() >= n_clusters \
            or tree.children_left.max() >= n_nodes or tree.children_right.max() >= n_nodes \
            or np.any(tree.children_left[inner] <= node[inner]) \
            or np.any(tree.children_right[inner] <= node[inner]) \
            or np.any(tree.feature[inner] < 0) or tree.feature.max() >= n_out:
        raise ModelFileError(f"{path}: tree arrays are inconsistent with {n_clusters} clusters")
    estimator.tree_ = tree
    estimator.labels_ = None
    return estimator
