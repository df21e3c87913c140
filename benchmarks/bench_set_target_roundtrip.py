"""Round trip of set-target over the virtual Due's pseudo-terminal: N requests, each waiting for
its TargetSolved answer; prints median, p95 and max in ms.

    python3 benchmarks/bench_set_target_roundtrip.py [--count 1000] [--seed 0]

Needs the virtual Due (cmake -S firmware -B build/firmware -G Ninja && cmake --build
build/firmware -j2). Targets are drawn uniformly in the default model's workspace box.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np
from tqdm import tqdm

from host.rig.client import RigClient
from host.rig.virtual_due import VirtualDue, VirtualDueNotBuilt


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=1000, help="number of set-target requests")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random targets")
    args = parser.parse_args(argv)
    if args.count < 1:
        parser.error("--count must be at least 1")
    rng = np.random.default_rng(args.seed)
    low, high = np.array([-60.0, -60.0, -225.0]), np.array([60.0, 60.0, -180.0])
    targets = rng.uniform(low, high, size=(args.count, 3))
    try:
        due = VirtualDue(max_runtime_s=600)
    except VirtualDueNotBuilt as error:
        print(error, file=sys.stderr)
        return 2
    times_ms = []
    with due, RigClient(due.pty_path, timeout=2.0) as client:
        info = client.info()
        for x, y, z in tqdm(targets, desc="set_target", unit="req"):
            start = time.perf_counter()
            client.set_target(x, y, z)
            times_ms.append((time.perf_counter() - start) * 1e3)
    ordered = sorted(times_ms)
    p95 = ordered[min(len(ordered) - 1, int(np.ceil(0.95 * len(ordered))) - 1)]
    print(f"board {info.board_id} firmware {info.firmware_version}, model "
          f"{info.model_id.hex()} ({info.model_clusters} clusters)")
    print(f"set_target round trip over the pty, {len(times_ms)} requests: "
          f"median {statistics.median(times_ms):.3f} ms, p95 {p95:.3f} ms, "
          f"max {ordered[-1]:.3f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
