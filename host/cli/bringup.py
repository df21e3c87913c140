"""`host` commands for the first hour at a rig: status, vent, estop, clear-fault, set-digits,
set-limits. Each opens the board given by --port, the Due found by its USB ids, or a virtual Due
started for the one command (--virtual; host.rig.connect). (boot-trajectory: host.cli.stored.)"""
from __future__ import annotations

import argparse
import functools
import json
import time

from host.cli.common import CommandError, positive_float
from host.firmware_constants import MCKIBBEN_MAX_DIGIT, SILICONE_MAX_DIGIT
from host.rig.link_timeout import LINK_TIMEOUT_RANGE_MS

# max digit per channel of each module
MODULE_LIMITS = {"silicone": SILICONE_MAX_DIGIT, "mckibben": MCKIBBEN_MAX_DIGIT}


def board_command(func):
    """Turn the rig's exceptions into the CLI's one-line error (exit 2): board refusals read
    'board refused set_digits: ERR_FAULT (...)'."""
    @functools.wraps(func)
    def run(args):
        from host.rig.errors import RigException
        from host.rig.virtual_due import VirtualDueError
        try:
            return func(args)
        except (RigException, VirtualDueError) as error:
            lines = str(error).splitlines() + list(getattr(error, "__notes__", ()))
            raise CommandError("; ".join(lines)) from error
    return run


# ----------------------------------------------------------------------------- argument types
def digit(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer digit 0-255") from None
    if not 0 <= value <= 255:
        raise argparse.ArgumentTypeError(f"{text!r} is not a digit 0-255")
    return value


def link_timeout_ms(text):
    low, high = LINK_TIMEOUT_RANGE_MS
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer number of ms") from None
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(f"{text!r} is outside the board's {low}..{high} ms")
    return value


# ----------------------------------------------------------------------------- summaries
def _enum(enum_type, value, prefix):
    """FAULT_BAD_FRAMES -> 'bad frames'; a value newer than this host -> its number."""
    try:
        return enum_type.Name(value).removeprefix(prefix).lower().replace("_", " ")
    except ValueError:
        return str(value)


def _numbers(values):
    return " ".join(str(v) for v in values)


def boot_trajectory_record(info):
    """The stored trajectory Info reports (None when nothing is stored), as JSON-ready values."""
    from host.rig import rig_pb2
    stored = info.boot_trajectory
    if not (stored.stored or stored.present):  # a protocol 1 board stores only boot ones
        return None
    record = {"kind": _enum(rig_pb2.TrajectoryKind, stored.kind, "TRAJECTORY_KIND_"),
              "shape": _enum(rig_pb2.TrajectoryShape, stored.shape, "TRAJECTORY_"),
              "name": stored.name, "point_count": stored.point_count,
              "dwell_ms": stored.dwell_ms, "loops": stored.loops, "rest_ms": stored.rest_ms,
              "plays_at_power_up": stored.present, "learned": None}
    if stored.HasField("learned"):
        learned = stored.learned
        record["learned"] = {"model_id": learned.model_id.hex() or None, "passes": learned.passes,
                             "kept_pass": learned.kept_pass,
                             "error_mean_mm": round(learned.error_mean_mm, 4),
                             "error_max_mm": round(learned.error_max_mm, 4)}
    return record


def boot_trajectory_text(info):
    """One line saying what the board stores: kind, points, settings, what the learning
    recorded, whether it plays at power-up."""
    record = boot_trajectory_record(info)
    if not info.persistent_storage:
        return "none: the board reports no persistent storage"
    if record is None:
        return "none stored"
    what = "learned digits" if record["kind"] == "digits" else record["shape"]
    name = f"{record['name']!r}: " if record["name"] and record["name"] != what else ""
    text = (f"{name}{what}, {record['point_count']} points, dwell {record['dwell_ms']} ms, "
            f"rest {record['rest_ms'] / 1000:g} s, {max(1, record['loops'])} loop(s)")
    learned = record["learned"]
    if learned is not None:
        text += (f"; learned with model {learned['model_id'] or '(none)'} in {learned['passes']} "
                 f"pass(es), kept pass {learned['kept_pass']}: {learned['error_mean_mm']:.2f} mm "
                 f"mean, {learned['error_max_mm']:.2f} max")
    return text + ("; played standalone after every reset" if record["plays_at_power_up"] else
                   "; not played at power-up (host play stored plays it)")


def status_record(info, status):
    """What `host status` reports, as plain JSON-ready values."""
    from host.rig import rig_pb2
    return {
        "board_id": info.board_id, "firmware_version": info.firmware_version,
        "protocol_version": info.protocol_version, "channel_count": info.channel_count,
        "digits": list(status.digits), "max_digit": list(info.max_digit),
        "fault": _enum(rig_pb2.FaultCause, status.fault, "FAULT_"),
        "watchdog_reset": info.watchdog_reset,
        "playback": _enum(rig_pb2.PlaybackState, status.playback, "PLAYBACK_"),
        "point_index": status.point_index, "point_count": status.point_count,
        "loop_index": status.loop_index, "standalone": status.standalone,
        "link_timeout_ms": info.link_timeout_ms,
        "configured_link_timeout_ms": info.configured_link_timeout_ms or info.link_timeout_ms,
        "link_timeout_leased": info.link_timeout_leased,
        "lease_end": _enum(rig_pb2.LeaseEnd, status.lease_end, "LEASE_END_"),
        "link_lost": status.link_lost,
        "model_id": info.model_id.hex() or None,
        "model_origin": _enum(rig_pb2.ModelOrigin, info.model_origin, "MODEL_"),
        "model_clusters": info.model_clusters, "model_tree_nodes": info.model_tree_nodes,
        "persistent_storage": info.persistent_storage,
        "boot_trajectory": boot_trajectory_record(info),
        "estop_input_wired": info.estop_input, "estop_input_active": status.estop_input,
        "uptime_ms": status.uptime_ms, "bad_frames": status.bad_frames,
        "dropped_frames": status.dropped_frames,
    }


def status_lines(info, status):
    r = status_record(info, status)
    fault = r["fault"] + (" (latched: host clear-fault leaves it)" if r["fault"] != "none" else "")
    playback = f"{r['playback']}, point {r['point_index']} of {r['point_count']}, loop {r['loop_index']}"
    if r["standalone"]:
        playback += ", standalone (ignores link loss)"
    model = "none"
    if r["model_id"]:
        origin = "" if r["model_origin"] == "none" else f"{r['model_origin']}, "
        model = (f"{r['model_id']} ({origin}{r['model_clusters']} clusters, "
                 f"{r['model_tree_nodes']} tree nodes)")
    estop = "not wired"
    if r["estop_input_wired"]:
        estop = "wired, ACTIVE" if r["estop_input_active"] else "wired, released"
    lines = [
        f"board         {r['board_id']}, firmware {r['firmware_version']}, protocol "
        f"{r['protocol_version']}, {r['channel_count']} channels",
        f"digits        {_numbers(r['digits'])} (limits {_numbers(r['max_digit'])})",
        f"fault         {fault}",
        f"playback      {playback}",
        f"link          timeout {r['link_timeout_ms']} ms"
        + (f" (leased for a run; configured {r['configured_link_timeout_ms']} ms)"
           if r["link_timeout_leased"] else "")
        + ", " + ("LOST: outputs were vented (the next set-digits or clear-fault clears it)"
                  if r["link_lost"] else "not lost"),
        f"model         {model}",
        f"stored        {boot_trajectory_text(info)}",
        f"e-stop input  {estop}",
        f"uptime        {r['uptime_ms'] / 1000:.3f} s, {r['bad_frames']} bad frame(s), "
        f"{r['dropped_frames']} dropped frame(s)",
    ]
    if r["watchdog_reset"]:
        lines.append("last reset    by the watchdog")
    return lines


def _report(args, record, lines):
    if args.json:
        print(json.dumps(record, indent=2))
    else:
        print("\n".join(lines))


# ----------------------------------------------------------------------------- commands
def _open(args, **options):
    from host.rig.connect import open_board_from_args
    return open_board_from_args(args, **options)


HARDWARE_ESTOP = ("the hardware e-stop input (pin 7 on the Due, active low) is the guarantee: "
                  "press it")


def _through_holder(args, error, command):
    """(info, status, holder pid) after `command` went through the control socket of the process
    that holds the port (host.rig.control); CommandError, one line, when none answers."""
    from host.rig import control
    port = args.port or error.port
    try:
        answer = control.request(port, command)
    except control.HolderSilent:
        what = {"estop": "the e-stop", "vent": "the vent", "status": "the status"}[command]
        raise CommandError(f"host {command}: {port} is held by another process, which did not "
                           f"answer {what} within {control.CONTROL_TIMEOUT_S * 1e3:.0f} ms"
                           + (f"; {HARDWARE_ESTOP}" if command != "status" else "")) from None
    except control.NoHolder:
        raise CommandError(f"host {command}: {port} is held by a process that serves no control "
                           f"socket ({control.socket_path(port)})"
                           + (f"; {HARDWARE_ESTOP}" if command != "status" else "")) from None
    except control.ControlError as failure:
        raise CommandError(f"host {command}: {failure}"
                           + (f"; {HARDWARE_ESTOP}" if command != "status" else "")) from None
    return answer["info"], answer["status"], answer["pid"]


def _board_or_holder(args, command, direct):
    """direct(client) -> (info, status) on the board, or the same through the port's holder;
    returns (info, status, a note naming the holder or None)."""
    from host.rig.errors import RigPortBusy
    try:
        with _open(args) as board:
            info, status = direct(board.client)
        return info, status, None
    except RigPortBusy as error:
        info, status, pid = _through_holder(args, error, command)
        return info, status, f"through the process holding the port (pid {pid})"


@board_command
def cmd_status(args):
    info, status, via = _board_or_holder(
        args, "status", lambda client: (client.info(), client.status()))
    record = status_record(info, status)
    if via:
        record["through"] = via
    _report(args, record, status_lines(info, status) + ([f"read          {via}"] if via else []))


@board_command
def cmd_vent(args):
    info, status, via = _board_or_holder(
        args, "vent", lambda client: (client.info(), (client.vent(), client.status())[1]))
    line = f"vented: digits {_numbers(status.digits)}, playback stopped"
    _report(args, {"digits": list(status.digits), "through": via},
            [line + (f" ({via}, which stops too)" if via else "")])


@board_command
def cmd_estop(args):
    info, status, via = _board_or_holder(
        args, "estop", lambda client: (client.info(), client.estop()))
    record = status_record(info, status)
    if via:
        record["through"] = via
    _report(args, record,
            ["emergency stop: outputs vented, playback stopped, fault latched until "
             "host clear-fault" + (f" ({via}, which stops too)" if via else "")]
            + status_lines(info, status))


@board_command
def cmd_clear_fault(args):
    with _open(args) as board:
        info, status = board.client.info(), board.client.clear_fault()
    _report(args, status_record(info, status),
            ["fault cleared; the outputs stay at 0 until set"] + status_lines(info, status))


@board_command
def cmd_set_digits(args):
    from host.rig.valve_session import valve_session
    with _open(args) as board:
        client = board.client
        info = client.info()
        if len(args.digits) != info.channel_count:
            raise CommandError(f"set-digits: {len(args.digits)} digit(s) given ("
                               f"{_numbers(args.digits)}), the board has {info.channel_count} "
                               f"channels: give one per channel, channel 0 first "
                               f"({' '.join(f'D{i}' for i in range(info.channel_count))})")
        hold = args.hold
        with valve_session(client, "host set-digits",
                           time_scale=client.time_scale if hold is not None else None) as valves:
            applied = client.set_digits(args.digits)
            record = {"requested": args.digits, "digits": list(applied.digits),
                      "clamped": applied.clamped, "held_s": 0.0, "vented": False}
            lines = [f"digits {_numbers(applied.digits)} applied"]
            if applied.clamped:
                lines[0] += (f" (clamped to the limits {_numbers(info.max_digit)}; asked "
                             f"{_numbers(args.digits)})")
            if hold is None:
                if board.virtual_due is not None:
                    lines.append("the virtual Due started for this command stops now (it vents)")
                else:
                    lines.append(f"the board vents them by itself after {info.link_timeout_ms} ms "
                                 "without a host (its link timeout); --hold S keeps them S seconds")
                valves.keep_outputs("left applied")
                _report(args, record, lines)
                return
            if not args.json:
                print("\n".join(lines + [f"holding for {hold:g} s (Ctrl-C vents at once)"]),
                      flush=True)
            start = time.monotonic()
            client.start_heartbeat()
            time.sleep(hold)
            client.stop_heartbeat()
            held_s = round(time.monotonic() - start, 3)
            if client.heartbeat_failures:
                raise CommandError(f"the link failed while holding: {client.heartbeat_error}")
    record.update(held_s=held_s, vented=True)
    if args.json:
        print(json.dumps(record, indent=2))
    else:
        print(f"held {held_s:g} s, {valves.outcome}")


@board_command
def cmd_set_limits(args):
    with _open(args) as board:
        client = board.client
        channels = client.info().channel_count
        if args.module is not None:
            values = [MODULE_LIMITS[args.module]] * channels
        elif args.max_digit is not None:
            if len(args.max_digit) == 1:
                values = args.max_digit * channels
            elif len(args.max_digit) == channels:
                values = args.max_digit
            else:
                raise CommandError(f"--max-digit: give one value for every channel or one per "
                                   f"channel ({channels}), got {len(args.max_digit)}")
        else:
            values = []
        if not values and args.link_timeout_ms is None:
            raise CommandError("set-limits: give --module, --max-digit or --link-timeout-ms "
                               "(see --help)")
        info = client.set_limits(values, args.link_timeout_ms or 0)
        status = client.status()
    record = {"max_digit": list(info.max_digit), "link_timeout_ms": info.link_timeout_ms,
              "digits": list(status.digits)}
    _report(args, record, [
        f"limits        {_numbers(info.max_digit)} digits per channel",
        f"link timeout  {info.link_timeout_ms} ms",
        f"digits        {_numbers(status.digits)}",
    ])


# ----------------------------------------------------------------------------- parser
def register(sub):
    """Add the bring-up commands to the `host` subparsers."""
    from host.rig.connect import add_board_arguments

    def command(name, func, help, description):
        p = sub.add_parser(name, help=help, description=description)
        add_board_arguments(p)
        p.add_argument("--json", action="store_true", help="print JSON instead of text")
        p.set_defaults(func=func)
        return p

    holder = (" When another command holds the port (host play, host acquire, ...), this goes "
              "through that process's control socket, which answers within 200 ms or is reported "
              "(exit 2).")
    command("status", cmd_status, "board identity, digits, fault, playback, link, limits, model",
            "Print what the board reports: identity, digits and limits, fault, playback, link "
            "timeout (configured, in force, leased) and link loss, model, boot trajectory, e-stop "
            "input, counters. Changes nothing (a standalone playback keeps playing)." + holder)
    command("vent", cmd_vent, "stop any playback and set every channel to 0",
            "Stop any playback and set every channel to 0 now; a command holding the port stops "
            "too." + holder)
    command("estop", cmd_estop, "software emergency stop: vent and latch a fault",
            "Software emergency stop: stops playback, vents every channel and latches "
            "FAULT_ESTOP; the board refuses outputs until host clear-fault. A command holding "
            "the port stops too." + holder + " It never takes the port by force: the hardware "
            "e-stop input (pin 7 on the Due) is the guarantee.")
    command("clear-fault", cmd_clear_fault, "leave the latched fault state (outputs stay 0)",
            "Leave the latched fault state (e-stop, bad frames, watchdog) and clear link "
            "loss; the outputs stay at 0 until set again.")

    p = command("set-digits", cmd_set_digits, "set the valve digits of every channel",
                "Set every channel at once, channel 0 first: one digit per channel of the board "
                "(fewer or more are refused); the board clamps each to its limit and says so. "
                "Without --hold the command returns at once and the board vents by itself after "
                "its link timeout without a host. With --hold the host keeps the link and vents "
                "at the end; Ctrl-C (exit 130), SIGTERM (143), SIGHUP (129) and host estop or "
                "host vent from another terminal (2) vent at once.")
    p.add_argument("digits", type=digit, nargs="+", metavar="DIGIT",
                   help="valve digit 0-255, one per channel (D0 D1 D2 for the three bellows)")
    p.add_argument("--hold", type=positive_float, metavar="S",
                   help="keep the digits S seconds (heartbeat), then vent; Ctrl-C vents early")

    p = command("set-limits", cmd_set_limits, "per-channel digit limits and the link timeout",
                f"Set the board's per-channel maximum digit ({SILICONE_MAX_DIGIT} for the "
                f"silicone module, {MCKIBBEN_MAX_DIGIT} for the McKibben module) and/or its link "
                "timeout. An output above its new limit is lowered at once.")
    limits = p.add_mutually_exclusive_group()
    limits.add_argument("--module", choices=sorted(MODULE_LIMITS),
                        help=f"the limits of a module: silicone {SILICONE_MAX_DIGIT}, mckibben "
                        f"{MCKIBBEN_MAX_DIGIT} on every channel")
    limits.add_argument("--max-digit", type=digit, nargs="+", metavar="D",
                        help="one limit for every channel, or one per channel")
    p.add_argument("--link-timeout-ms", type=link_timeout_ms, metavar="MS",
                   help="vent after MS ms of host silence (board ms, %d..%d)" % LINK_TIMEOUT_RANGE_MS)

