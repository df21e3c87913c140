"""The ``host`` command. Each module of this package adds one group of subcommands:

- `learning`: simulate, train, fk, ik, trajectory, study, demo
- `bringup`: status, vent, estop, clear-fault, set-digits, set-limits (the first hour at a rig)
- `board`: export-model, flash, upload, info, virtual-rig (a standing virtual Due with a
  simulated robot and tracker)
- `play`: play (a trajectory open loop, standalone or streamed, measured)
- `stored`: boot-trajectory show|clear|store (the trajectory the board keeps in flash, plain or
  learned) and the `stored` trajectory of play
- `characterization`: plan, calibrate, register, characterize
- `tracking`: import-c3d
- `acquisition`: acquire, acquire-status, acquire-export (durable, resumable static samples)

Every bad input ends with one line on stderr naming the problem and exit code 2.
"""
from __future__ import annotations

import sys

from host.cli import (acquisition, board, bringup, characterization, learning, play, stored,
                      tracking)
from host.cli.common import EXIT_BAD_INPUT, CommandError, Parser

COMMAND_GROUPS = (learning, bringup, board, play, stored, characterization, tracking, acquisition)


def build_parser():
    parser = Parser(prog="host", description="Host side of the soft continuum robot control stack "
                    "(thesis: local polynomial kinematics).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for group in COMMAND_GROUPS:
        group.register(sub)
    return parser


def main(argv=None):
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        args.func(args)
    except CommandError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (ValueError, OSError) as exc:  # DataError, ModelFileError, ClusteringError, PlanError...
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0


if __name__ == "__main__":
    sys.exit(main())
