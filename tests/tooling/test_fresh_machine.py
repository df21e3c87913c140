"""What a fresh machine runs: the firmware's plain CMake configure works after scripts/setup,
with a PATH of the system's directories only (no Python tool shims, no activated venv)."""

import os
import shutil
import subprocess
from pathlib import Path

from build_required import missing

REPO = Path(__file__).resolve().parents[2]
SYSTEM_PATH = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"


def test_plain_cmake_configure_finds_the_pinned_generator(tmp_path):
    if shutil.which("cmake", path=SYSTEM_PATH) is None:
        missing("cmake not installed (scripts/setup installs it)")
    done = subprocess.run(
        ["cmake", "-S", str(REPO / "firmware"), "-B", str(tmp_path / "build"), "-G", "Ninja"],
        env={"HOME": os.environ.get("HOME", "/root"), "PATH": SYSTEM_PATH},
        capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    cache = (tmp_path / "build" / "CMakeCache.txt").read_text()
    assert f"RIG_NANOPB_GENERATOR:FILEPATH={REPO}/.venv/bin/nanopb_generator" in cache
