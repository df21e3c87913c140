"""No heap on the board: the Cortex-M3 size image (the core, Eigen with it, and the compiled-in
model, linked as the Due links them) contains no allocator at all, so nothing in it can allocate
at run time. The native builds show the same for every model evaluation at run time
(EIGEN_RUNTIME_NO_MALLOC, tests/firmware/test_model.cpp)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
from build_required import missing

ROOT = Path(__file__).resolve().parents[2]
SIZE_IMAGE = ROOT / "build" / "firmware" / "cortex-m3" / "rig_size_image.elf"
ALLOCATORS = {"malloc", "_malloc_r", "calloc", "_calloc_r", "realloc", "_realloc_r", "free",
              "_free_r", "_Znwj", "_Znaj", "_ZdlPv", "_ZdaPv", "_sbrk", "_sbrk_r"}


def test_the_cortex_m3_image_links_no_allocator():
    nm = shutil.which("arm-none-eabi-nm")
    if nm is None or not SIZE_IMAGE.is_file():
        missing(f"needs {SIZE_IMAGE} (make firmware-size) and arm-none-eabi-nm (scripts/setup)")
    symbols = subprocess.run([nm, str(SIZE_IMAGE)], capture_output=True, text=True, check=True,
                             timeout=60).stdout.split()
    assert "_ZNK3rig5Model7inverseEPKfPKh" in symbols  # the inverse is in the image
    assert not ALLOCATORS & set(symbols), sorted(ALLOCATORS & set(symbols))
