#!/usr/bin/env python3
"""On-board model cost on the Due's Cortex-M3: executed instructions per inverse, counted by
m3count under QEMU, for 256 reachable targets (the simulated module's tips at random digits),
and the bytes of the model images.

Measured: the tree walk; the order-1 path (tree + affine + clamp + round, what every board ran
before refinement); the compiled-in model (candidates + refinement + quantisation-aware digits);
a 64-cluster order-3 model (the size goal). Instructions, not cycles: the estimate in cycles
and milliseconds at 84 MHz is printed with how it is made.

    python3 benchmarks/bench_board_model.py        # needs m3count (its ./setup once), the venv
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
M3COUNT = Path(os.environ.get("M3COUNT", REPO.parent / "shared" / "tools" / "m3count" / "m3count"))
EIGEN = Path(os.environ.get("RIG_EIGEN_INCLUDE_DIR", "/usr/include/eigen3"))  # libeigen3-dev
# The Due's flags for the core: no exceptions or RTTI, Eigen's assertions compiled out (the Due
# build defines EIGEN_NO_DEBUG, the size build NDEBUG), no fused multiply-add.
CFLAGS = "-ffp-contract=off -fno-exceptions -fno-rtti -DNDEBUG"
CPU_MHZ = 84.0
# Cycles per instruction on the SAM3X8E running from flash (4 wait states at 84 MHz behind a
# 128-bit prefetch buffer): 1 for most ALU instructions, 2 for loads, 3 + a refetch for taken
# branches; the soft-float routines branch often. 1.4 .. 2.0 brackets such code (see the note).
CPI_RANGE = (1.4, 2.0)


def array(name, data: bytes) -> str:
    rows = [", ".join(f"0x{b:02X}" for b in data[i:i + 24]) for i in range(0, len(data), 24)]
    return f"alignas(4) const uint8_t {name}[{len(data)}] = {{\n" + ",\n".join(rows) + "\n};\n"


def main() -> int:
    if not M3COUNT.is_file():
        print(f"error: m3count not found at {M3COUNT} (set M3COUNT=)", file=sys.stderr)
        return 2
    from host.board_model import BoardLimits, build_image, read_image
    from host.learn import LocalPolynomialKinematics
    from host.sim import PneumaticModule

    compiled_source = (REPO / "firmware/model/compiled_in_model.cpp").read_text()
    compiled = read_image(bytes(int(b, 16) for b in re.findall(r"0x([0-9A-F]{2})",
                                                              compiled_source.split("= {", 1)[1])))
    robot = PneumaticModule()
    rng = np.random.default_rng(2)
    targets = robot.tip(rng.uniform(0, 82, size=(256, 3)))
    digits = rng.integers(0, 83, size=(8000, 3)).astype(float)
    tips = robot.tip(digits) + rng.normal(0, 0.7, size=digits.shape)
    fitted = {k: LocalPolynomialKinematics(n_clusters=k, order=3, random_state=0, n_candidates=2,
                                           quantize=True, refine_iterations=2).fit(digits, tips)
              for k in (4, 14, 64)}
    images = [  # (region name, image or None for the compiled-in one)
        ("order-1 path, 14 clusters: tree + affine + clamp + round",
         build_image(fitted[14], bytes(16), BoardLimits(refine_order=0))),
        ("order-1 path, 64 clusters", build_image(fitted[64], bytes(16), BoardLimits(refine_order=0))),
        ("compiled-in: candidates + refinement + digits", None),
        ("4 clusters order 3: 2 candidates, 2 iterations, quantize", build_image(fitted[4], bytes(16))),
        ("14 clusters order 3: 2 candidates, 2 iterations, quantize", build_image(fitted[14], bytes(16))),
        ("64 clusters order 3: 2 candidates, 2 iterations, quantize", build_image(fitted[64], bytes(16))),
    ]
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        header = ["#pragma once", "#include <cstddef>", "#include <cstdint>",
                  f"constexpr int kTargetCount = {len(targets)};",
                  "const float kTargets[kTargetCount][3] = {",
                  ",\n".join("  {%.9gf, %.9gf, %.9gf}" % tuple(float(np.float32(v)) for v in t)
                             for t in targets) + "};"]
        for i, (_, image) in enumerate(images):
            if image is not None:
                header.append(array(f"kImage{i}", image.data))
        header.append("struct BenchImage { const char* name; const uint8_t* data; size_t length; };")
        header.append("const BenchImage kImages[] = {" + ", ".join(
            f'{{"{name}", kImage{i}, sizeof kImage{i}}}' if image is not None else f'{{"{name}", nullptr, 0}}'
            for i, (name, image) in enumerate(images)) + "};")
        (work / "bench_inputs.h").write_text("\n".join(header) + "\n")
        core = REPO / "firmware/lib/rig_core"
        sources = [REPO / "benchmarks/m3/bench_model.cpp", core / "src/model.cpp",
                   core / "src/model_image.cpp", core / "src/crc32.cpp",
                   REPO / "firmware/model/compiled_in_model.cpp"]
        done = subprocess.run([str(M3COUNT), "-I", str(core / "include"), "-I", str(work),
                               "-I", str(EIGEN), "--cflags", CFLAGS, "--keep", str(work / "keep"),
                               *map(str, sources)], capture_output=True, text=True)
        print(done.stdout)
        if done.returncode != 0:
            print(done.stderr, file=sys.stderr)
            return 1
    print(f"compiled-in model {compiled.model_id.hex()}: {compiled.clusters} clusters, "
          f"{compiled.tree_node_count} tree nodes, refine order {compiled.refine_order}, "
          f"{compiled.candidates} candidates, {compiled.refine_iterations} iterations; "
          f"{len(compiled.data)} bytes: {compiled.part_sizes()}")
    for name, image in images:
        if image is not None:
            print(f"{name.split(':')[0]}: {image.tree_node_count} tree nodes; {len(image.data)} "
                  f"bytes: {image.part_sizes()}")
    rows = {m.group(1).strip(): (float(m.group(4)), int(m.group(6))) for m in re.finditer(
        r"^(.+?)\s+call\s+(\d+)\s+(\d+)\s+([\d.]+)\s+([\d.]+)\s+(\d+)$", done.stdout, re.M)}
    print("\nestimated time per inverse at 84 MHz (cycles = instructions x CPI "
          f"{CPI_RANGE[0]}..{CPI_RANGE[1]}):")
    for name, (median, worst) in rows.items():
        if "baseline" in name:
            continue
        lo, hi = (median * CPI_RANGE[0], worst * CPI_RANGE[1])
        print(f"  {name:55s} median {median:9.0f} instr, max {worst:9d}: "
              f"{lo / CPU_MHZ / 1000:.3f} .. {hi / CPU_MHZ / 1000:.3f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
