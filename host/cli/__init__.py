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

Every bad input ends with one line on stderr naming the problem and exit code 2. SIGINT,
SIGTERM and SIGHUP end any command with one line and exit 130, 143, 129 (a command that moves
valves vents first: host.rig.valve_session).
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


def _input_error(error: ValueError) -> bool:
    """The validation's own errors (DataError, ModelFileError, PlanError, ... : host's
    ValueError subclasses, each naming the file, line or value) are bad input; a bare
    ValueError from numpy, scikit-learn or host code is a bug and keeps its traceback."""
    kind = type(error)
    return kind is not ValueError and kind.__module__.startswith("host.")


def _os_error_line(error: OSError, args) -> str:
    """An OSError names its file; one without (a write to a full disk) names --out."""
    if error.errno is None:  # raised with a message of its own (VirtualDueNotBuilt, ...)
        return str(error)
    reason = error.strerror or str(error)
    if error.filename is not None:
        return f"{error.filename}: {reason}"
    out = getattr(args, "out", None)
    return f"--out {out}: {reason}" if out is not None else str(error)


def _say(line: str) -> None:
    """One line on stderr; after SIGHUP the terminal may be gone, which must not cost a
    traceback: then stdout and stderr go nowhere."""
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)


def main(argv=None):
    from host.rig.valve_session import Stopped, stop_on_signals
    parser = build_parser()
    args = None
    try:
        with stop_on_signals():  # SIGINT, SIGTERM, SIGHUP: one line and 130, 143, 129
            args = parser.parse_args(argv)
            args.func(args)
    except CommandError as exc:
        _say(f"error: {exc}")
        return EXIT_BAD_INPUT
    except ValueError as exc:  # DataError, ModelFileError, ClusteringError, PlanError...
        if not _input_error(exc):
            raise
        _say(f"error: {exc}")
        return EXIT_BAD_INPUT
    except OSError as exc:
        _say(f"error: {_os_error_line(exc, args)}")
        return EXIT_BAD_INPUT
    except Stopped as stop:
        if stop.command is None and getattr(args, "command", None):
            stop.command = f"host {args.command}"
        _say(stop.line())
        return stop.exit_code
    except KeyboardInterrupt:  # signals not handled here (not the main thread): Ctrl-C all the same
        _say("stopped: interrupted (Ctrl-C)")
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
