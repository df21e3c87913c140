"""What every run folder records: the software versions, and a fresh folder to write into."""
from __future__ import annotations

import datetime as _dt
import os
import platform
from pathlib import Path


def versions() -> dict:
    """Versions of the host package and the libraries its numbers depend on."""
    from importlib.metadata import PackageNotFoundError, version

    import joblib
    import matplotlib
    import numpy
    import scipy
    import sklearn
    try:
        host_version = version("softarm-host")
    except PackageNotFoundError:  # running from a source tree without installing
        host_version = "not installed"
    return {"host": host_version, "python": platform.python_version(), "numpy": numpy.__version__,
            "scipy": scipy.__version__, "scikit-learn": sklearn.__version__,
            "joblib": joblib.__version__, "matplotlib": matplotlib.__version__}


def timestamped_folder(out_root) -> Path:
    """A new folder `<out_root>/<UTC time>` (with a suffix when that exists already)."""
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    folder = Path(out_root) / stamp
    suffix = 1
    while folder.exists():
        folder = Path(out_root) / f"{stamp}-{suffix}"
        suffix += 1
    folder.mkdir(parents=True)
    return folder


class RunFolderError(ValueError):
    """A run folder that cannot be written; the message names it."""


def check_run_folder(path) -> Path:
    """`path` as a run folder to create later: refused when it is a file or holds anything (a
    run never overwrites another), or when it could not be created (a parent is a file, not
    writable). Creates nothing: a command refused later leaves no folder behind."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise RunFolderError(f"--out {path}: exists and is not a folder")
    if path.is_dir() and any(path.iterdir()):
        raise RunFolderError(f"--out {path}: folder is not empty; give a new one")
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise RunFolderError(f"--out {path}: {existing} is a file, so the folder cannot be created")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise RunFolderError(f"--out {path}: {existing} is not writable")
    return path


def new_run_folder(path) -> Path:
    """`path` as an empty folder to write a run into, made with its parents when missing
    (check_run_folder's refusals apply)."""
    path = check_run_folder(path)
    path.mkdir(parents=True, exist_ok=True)
    return path
