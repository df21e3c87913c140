"""One home for what the firmware and the host must agree on: the core's headers
(firmware/lib/rig_core/include/rig/config.hpp, model_image.hpp, model.hpp). The host's copy,
host/firmware_constants.py, is generated from them by scripts/firmware-constants; it fails here
while it is stale, and every value in it is checked against the C++ compiler's. The host's
modules take their bounds from it (or, with a board connected, from the board's Info)."""
from __future__ import annotations

import importlib.machinery
import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from build_required import missing

import host.firmware_constants as fc

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "firmware-constants"
HEADERS = REPO / "firmware" / "lib" / "rig_core" / "include"


def generator():
    loader = importlib.machinery.SourceFileLoader("firmware_constants_script", str(SCRIPT))
    spec = importlib.util.spec_from_loader(loader.name, loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def run_check(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), "--check", "--root", str(root)],
                          capture_output=True, text=True, timeout=60)


def regenerate(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), "--root", str(root)], capture_output=True,
                          text=True, timeout=60)


def test_the_generated_constants_are_the_headers():
    done = run_check(REPO)
    assert done.returncode == 0, done.stderr


def copy_of_the_repository(tmp_path: Path) -> Path:
    root = tmp_path / "repo"
    shutil.copytree(HEADERS, root / "firmware" / "lib" / "rig_core" / "include")
    (root / "host").mkdir()
    shutil.copy(REPO / "host" / "firmware_constants.py", root / "host")
    return root


def test_a_changed_header_makes_the_copy_stale_naming_the_constant(tmp_path):
    root = copy_of_the_repository(tmp_path)
    config = root / "firmware/lib/rig_core/include/rig/config.hpp"
    config.write_text(config.read_text().replace("kMaxLinkTimeoutMs = 600000;",
                                                 "kMaxLinkTimeoutMs = 900000;"))
    done = run_check(root)
    assert done.returncode == 1
    assert ("firmware_constants.py is stale: MAX_LINK_TIMEOUT_MS is 600000 there, 900000 in the "
            "headers") in done.stderr
    # regenerated, the copy is current again, and what derives from a changed constant follows it
    assert regenerate(root).returncode == 0 and run_check(root).returncode == 0
    config.write_text(config.read_text().replace("kModelSlotPages = 490;",
                                                 "kModelSlotPages = 400;"))
    assert "MODEL_SLOT_PAGES is 490 there, 400 in the headers" in run_check(root).stderr
    assert regenerate(root).returncode == 0
    assert "\nMODEL_CAPACITY = 102400\n" in (root / "host/firmware_constants.py").read_text()


def test_every_generated_value_is_the_compilers(tmp_path):
    """The generator evaluates each expression as C++ does: the compiler agrees with all of them."""
    cxx = shutil.which("c++")
    if cxx is None:
        missing("c++ not installed (scripts/setup installs g++)")
    script = generator()
    checks = ['#include "rig/config.hpp"', '#include "rig/model_image.hpp"',
              '#include "rig/model.hpp"', "namespace rig {"]
    count = 0
    for _, found in script.constants(REPO):
        for name, value, _, _ in found:
            python = script.python_name(name)
            assert getattr(fc, python) == value, python
            if isinstance(value, str):
                checks.append(f'static_assert(__builtin_strcmp({name}, "{value}") == 0, '
                              f'"{python}");')
            elif isinstance(value, float):
                checks.append(f'static_assert({name} == static_cast<decltype({name})>({value!r}), '
                              f'"{python}");')
            else:
                checks.append(f'static_assert({name} == {value}, "{python}");')
            count += 1
    checks.append("}  // namespace rig")
    source = tmp_path / "constants.cpp"
    source.write_text("\n".join(checks) + "\n")
    done = subprocess.run([cxx, "-std=c++17", "-fsyntax-only", f"-I{HEADERS}", str(source)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    assert count > 60  # every constexpr of the three headers, not a sample


def test_the_generator_refuses_what_it_cannot_evaluate_naming_the_line(tmp_path):
    root = copy_of_the_repository(tmp_path)
    config = root / "firmware/lib/rig_core/include/rig/config.hpp"
    text = config.read_text()
    line = text[:text.index("constexpr uint32_t kMaxLoops")].count("\n") + 1
    config.write_text(text.replace("kMaxLoops = 100000;", "kMaxLoops = sizeof(int) * 2;"))
    done = run_check(root)
    assert done.returncode == 2
    assert done.stderr.strip() == f"error: {config}:{line}: cannot evaluate 'sizeof(int) * 2'"


# ------------------------------------------------------------------ the host takes them from there
def test_the_hosts_copies_are_the_boards():
    from host.board_model import reference
    from host.board_model.image import BoardLimits
    from host.cli.bringup import MODULE_LIMITS
    from host.learn.estimator import MAX_REFINE_ITERATIONS
    from host.learn.tree import CANDIDATE_SLOTS
    from host.rig import client, framing
    from host.rig.dac_tap import DAC_CHANNELS
    from host.rig.link_timeout import LINK_TIMEOUT_RANGE_MS
    from host.rig_settings import ACTUATORS, MAX_CHANNELS, RigSettings
    from host.trajectory import LEMNISCATE_LENGTH_PER_RADIUS, MAX_POINTS

    limits = BoardLimits()
    assert LINK_TIMEOUT_RANGE_MS == (fc.MIN_LINK_TIMEOUT_MS, fc.MAX_LINK_TIMEOUT_MS)
    assert MAX_CHANNELS == client.MAX_CHANNELS == limits.channels == fc.MAX_CHANNELS
    assert DAC_CHANNELS == fc.DAC_OUTPUTS
    assert MODULE_LIMITS == {"silicone": fc.SILICONE_MAX_DIGIT, "mckibben": fc.MCKIBBEN_MAX_DIGIT}
    assert {m: a["limit"] for m, a in ACTUATORS.items()} == MODULE_LIMITS
    assert RigSettings().limits == (fc.DEFAULT_MAX_DIGIT,) * 3
    assert CANDIDATE_SLOTS == limits.candidates == fc.MAX_CANDIDATES
    assert MAX_REFINE_ITERATIONS == limits.iterations == fc.MAX_REFINE_ITERATIONS
    assert reference.QUANTIZE_MAX_CHANNELS == limits.quantize_channels == fc.MAX_QUANTIZE_CHANNELS
    assert limits.capacity == fc.MODEL_CAPACITY and limits.clusters == fc.MAX_MODEL_CLUSTERS
    assert limits.leaves == fc.MAX_TREE_LEAVES and limits.refine_order == fc.MAX_REFINE_ORDER
    assert (framing.MAX_PAYLOAD, framing.MAX_ENCODED) == (fc.MAX_PAYLOAD, fc.MAX_ENCODED_FRAME)
    assert client.PROTOCOL_VERSION == fc.PROTOCOL_VERSION and MAX_POINTS == fc.MAX_GENERATED_POINTS
    assert client.STORED_NAME_MAX == fc.STORED_NAME_SIZE - 1
    assert client.MODEL_CHUNK == fc.FLASH_PAGE_SIZE
    assert reference.INITIAL_DAMPING == reference.F32(fc.INITIAL_DAMPING)
    assert reference.ORDERABLE == reference.F32(fc.MAX_ORDERABLE_COST)
    assert LEMNISCATE_LENGTH_PER_RADIUS == fc.LEMNISCATE_LENGTH_PER_RADIUS


@pytest.mark.parametrize("argv, message", [
    (["train", "data.csv", "--out", "m.json", "--candidates", "9"],
     "'9' must be an integer from 1 to 8"),
    (["train", "data.csv", "--out", "m.json", "--refine-iterations", "33"],
     "'33' must be an integer from 0 to 32"),
])
def test_the_cli_refuses_what_the_board_cannot_run(argv, message, capsys):
    from host.cli import main
    assert main(argv) == 2
    assert message in capsys.readouterr().err
