"""A test that needs a built binary fails under make test instead of skipping: make test sets
RIG_REQUIRE_BUILD=1 (tests/build_required.py); a plain pytest still skips it, naming the build
command. Shown on a real test, the virtual Due's, with its binary pointed at a missing path."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
A_RIG_TEST = "tests/rig/test_virtual_due.py::test_boot_zeroes_the_outputs"
# The skips that remain: what make test cannot provide. Anything that needs a build or a tool
# scripts/setup installs goes through build_required.missing instead.
ENVIRONMENT_SKIPS = {
    ("tests/rig/test_proto_gencode.py", "byte comparison needs protoc"),  # another distribution
    ("tests/tooling/test_platformio_pins.py", "cannot fetch the nanopb"),  # no package index
}


def run_pytest(env_changes: dict) -> subprocess.CompletedProcess:
    env = {**os.environ, "RIG_VIRTUAL_DUE": str(REPO / "build" / "no-such-dir" / "virtual_due")}
    env.pop("RIG_REQUIRE_BUILD", None)
    env.update(env_changes)
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           A_RIG_TEST], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=300)


def test_a_missing_binary_fails_under_make_tests_variable_and_skips_without_it():
    required = run_pytest({"RIG_REQUIRE_BUILD": "1"})
    assert required.returncode == 1, required.stdout[-2000:]
    assert re.search(r"\b1 error\b|\b1 failed\b", required.stdout), required.stdout[-2000:]
    assert "virtual Due not built" in required.stdout and "RIG_REQUIRE_BUILD=1" in required.stdout
    plain = run_pytest({})
    assert plain.returncode == 0, plain.stdout[-2000:]
    assert re.search(r"\b1 skipped\b", plain.stdout), plain.stdout[-2000:]


def test_make_test_sets_the_variable_for_pytest():
    makefile = (REPO / "Makefile").read_text()
    recipe = re.search(r"^test:.*\n((?:\t.*\n)+)", makefile, re.M).group(1)
    assert re.search(r"^\tRIG_REQUIRE_BUILD=1 \S+ -m pytest", recipe, re.M), recipe


def test_every_other_skip_goes_through_build_required():
    found = set()
    for path in (REPO / "tests").rglob("*.py"):
        if path.name == "build_required.py":
            continue
        for line in path.read_text().splitlines():
            if re.search(r"pytest\.skip\(|mark\.skipif|pytest\.mark\.skip\b", line):
                message = re.search(r"""\(f?["'](.*?)(?:\{|["'])""", line)
                text = message.group(1) if message else line.strip()
                found.add((str(path.relative_to(REPO)), text))
    unknown = {(path, text) for path, text in found
               if not any(path == known_path and text.startswith(known)
                          for known_path, known in ENVIRONMENT_SKIPS)}
    assert not unknown, f"skips make test would not notice (use build_required.missing): {unknown}"
