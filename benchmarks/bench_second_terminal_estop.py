"""An e-stop from a second process while another command holds the port: the time from the
request leaving this process to the all-zero DAC latch, over N rounds; prints median, p95 and
max in ms, and how long the holder took to exit.

    python3 benchmarks/bench_second_terminal_estop.py [--rounds 20] [--time-scale 20]

Each round starts `host set-digits 30 30 30 --hold 600` against a virtual Due (the holder),
waits for its digits on the DAC tap, sends `estop` through the holder's control socket
(host.rig.control), and clears the fault after. Needs the virtual Due (make firmware).
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

import numpy as np

from host.rig import control
from host.rig.client import RigClient
from host.rig.dac_tap import DacTap
from host.rig.virtual_due import VirtualDue, VirtualDueNotBuilt

CLI = "import sys; from host.cli import main; sys.exit(main())"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--time-scale", type=float, default=20.0)
    args = parser.parse_args(argv)
    tap = DacTap()
    try:
        due = VirtualDue(dac_udp_port=tap.port, time_scale=args.time_scale, max_runtime_s=3600)
    except VirtualDueNotBuilt as error:
        print(error, file=sys.stderr)
        return 2
    vent_ms, exit_ms = [], []
    with due:
        for _ in range(args.rounds):
            seen = len(tap.latches())
            holder = subprocess.Popen(
                [sys.executable, "-c", CLI, "set-digits", "30", "30", "30", "--hold", "600",
                 "--port", due.pty_path, "--time-scale", f"{args.time_scale:g}"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            try:
                tap.wait_for(lambda latch: latch.codes[:3] == (30, 30, 30), 30, after=seen)
                while not control.socket_path(due.pty_path).exists():
                    time.sleep(0.001)
                before = len(tap.latches())
                sent = time.monotonic()
                control.request(due.pty_path, "estop", timeout_s=1.0)
                vent = tap.wait_for(lambda latch: not any(latch.codes[:3]), 5, after=before)
                vent_ms.append((vent.received_s - sent) * 1e3)
                holder.wait(10)
                exit_ms.append((time.monotonic() - sent) * 1e3)
            finally:
                holder.kill()
                holder.wait()
            with RigClient(due.pty_path, control=False) as client:
                client.clear_fault()
    tap.close()

    def describe(values):
        ordered = sorted(values)
        p95 = ordered[min(len(ordered) - 1, int(np.ceil(0.95 * len(ordered))) - 1)]
        return (f"median {statistics.median(values):.2f} ms, p95 {p95:.2f} ms, "
                f"max {ordered[-1]:.2f} ms")

    print(f"e-stop through the holder's control socket, {len(vent_ms)} rounds, time scale "
          f"{args.time_scale:g}:")
    print(f"  request sent -> all-zero DAC latch: {describe(vent_ms)}")
    print(f"  request sent -> holder exited (one line, exit 2): {describe(exit_ms)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
