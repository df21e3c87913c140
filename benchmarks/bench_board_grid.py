#!/usr/bin/env python3
"""The board-versus-host goal grid of issue 14 (tests/rig/board_grid.py): 2 plants x 4/14/64
clusters x (order, ik order) in (1,1) (2,1) (2,2) (3,1) (3,2) (3,3), `--candidates 2 --refine
--quantize`, 2 refinement iterations; targets the noise-free static tips of 2000 random whole-digit
vectors (seed 0), graded by the plant's noise-free static tip. Goal per cell: the board's mean
within 2 % of the host's, the board's max at most 1.2 x the host's max. Prints all 36 cells and
which meet the goal (the board through its float32 reference, which equals the native core and
the Cortex-M3 bit for bit: tests/rig/test_board_grid_bit_exact.py).

    python3 benchmarks/bench_board_grid.py        # about 15 s
"""
from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests" / "rig")]

from board_grid import CELLS, evaluate  # noqa: E402


def main() -> int:
    print(f"{'plant':34s} {'K':>3s} {'order':>5s} {'ik':>3s} {'host mean':>10s} {'host max':>9s} "
          f"{'board mean':>11s} {'board max':>10s}  goal")
    met = 0
    for cell in CELLS:
        plant, k, order, ik = cell
        r = evaluate(cell)
        ok = r.board_mean <= 1.02 * r.host_mean and r.board_max <= 1.2 * r.host_max
        met += ok
        print(f"{plant:34s} {k:3d} {order:5d} {ik:3d} {r.host_mean:10.3f} {r.host_max:9.2f} "
              f"{r.board_mean:11.3f} {r.board_max:10.2f}  {'met' if ok else 'MISSED'}", flush=True)
    print(f"goal met on {met} of {len(CELLS)} cells")
    return 0


if __name__ == "__main__":
    sys.exit(main())
