"""The model file: one versioned JSON document holding a fitted LocalPolynomialKinematics.

Layout::

    {"format": "softarm-local-polynomial-kinematics", "version": 2,
     "model_id": "<32 hex chars>",
     "model": {...the estimator's to_dict(): params, n_points, scaling, centroids, clusters, tree},
     "metadata": {...training record: data file, sha256, seed, input unit, errors, versions, date...}}

The estimator owns what "model" holds (`LocalPolynomialKinematics.to_dict` / `from_dict`, each
fitted part storing its own fields, `host.learn.serial`); this module only handles the format
name, the version, the hash and the metadata.

The model id is the first 16 bytes (32 hex chars) of the sha256 of the canonical JSON of "model"
(sorted keys, no spaces); the firmware carries those 16 bytes to say which model it runs. Every
constructor parameter is part of "model", so two models that differ in any parameter have
different ids. Metadata is not hashed: retraining the same data with the same seed gives the
same id. Floats are written by Python's repr (shortest text that reads back to the same
double), so a reloaded model predicts bit-identically.

Version 1 (up to 2026-12) kept the scaling at the top level, stored n_inputs, ik_order and k_min
(all derived) and did not store output_clamp. Version-1 files are still read (their ids are
unchanged: the hash is checked on the content as stored); they load with output_clamp "bounds",
the default, which is also how they always loaded.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import platform
from pathlib import Path

import numpy as np

from host.firmware_constants import MODEL_ID_SIZE as MODEL_ID_BYTES  # what the board reports
from host.learn.estimator import LocalPolynomialKinematics

FORMAT_NAME = "softarm-local-polynomial-kinematics"
FORMAT_VERSION = 2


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
    """The hashed part of the file: the estimator's `to_dict`."""
    if not hasattr(estimator, "clusters_"):
        raise ValueError("the estimator is not fitted; call fit before saving")
    return estimator.to_dict()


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


class _NonFiniteNumber(ValueError):
    def __init__(self, token):
        super().__init__(token)
        self.token = token


def _refuse_constant(token):
    """json.loads accepts NaN and Infinity, which this writer never writes (allow_nan=False)."""
    raise _NonFiniteNumber(token)


def _line_column(text, position):
    line = text.count("\n", 0, position) + 1
    return line, position - (text.rfind("\n", 0, position) + 1) + 1


def read_model_document(path) -> dict:
    """Parse and verify a model file (format, version, hash); returns the JSON document."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # tolerate an editor's byte-order mark
    except FileNotFoundError:
        raise ModelFileError(f"{path}: model file not found") from None
    except IsADirectoryError:
        raise ModelFileError(f"{path}: is a folder, not a model file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ModelFileError(f"{path}: cannot read model file ({error})") from None
    if not text.strip():
        raise ModelFileError(f"{path}: empty model file")
    try:
        document = json.loads(text, parse_constant=_refuse_constant)
    except _NonFiniteNumber as error:
        line, column = _line_column(text, text.find(error.token))
        raise ModelFileError(f"{path}: corrupt model file, {error.token} at line {line} column "
                             f"{column} is not a finite number") from None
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


def load_model(path):
    """Read a model file; returns (fitted estimator ready for predict/inverse, metadata)."""
    document = read_model_document(path)
    content = document["model"]
    if document["version"] == 1:
        content = _content_of_version_1(content, path)
    try:
        estimator = LocalPolynomialKinematics.from_dict(content)
    except ValueError as error:  # FormatError and parameter errors name the part and field
        raise ModelFileError(f"{path}: invalid model section: {error}") from None
    except (TypeError, KeyError, IndexError, AttributeError) as error:
        raise ModelFileError(f"{path}: invalid model section ({type(error).__name__}: {error})") from None
    metadata = document.get("metadata", {})
    if not isinstance(metadata, dict):
        raise ModelFileError(f"{path}: model file 'metadata' is not a JSON object")
    return estimator, metadata


def _content_of_version_1(content: dict, path) -> dict:
    """Version-1 "model" section in today's layout (see the module doc)."""
    content = dict(content)
    try:
        content["scaling"] = {"input_min": content.pop("input_min"),
                              "input_max": content.pop("input_max")}
    except KeyError as missing:
        raise ModelFileError(f"{path}: invalid model section: model is missing {missing}") from None
    for derived in ("n_inputs", "ik_order", "k_min"):
        content.pop(derived, None)
    return content
