"""`host` commands for the model on the board and the rig it drives: export-model, flash,
upload, info, play, virtual-rig.

One model path: a host model file (host train) -> export-model (the board's model image, as C++
for the firmware build) or upload (the same image over the protocol into the board's flash) ->
play (the board inverts the trajectory itself, or the host streams digits) -> a run folder.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

from host.cli.bringup import board_command
from host.cli.common import CommandError, finite_float, noise_mm, out_folder, positive_float

REPO_ROOT = Path(__file__).resolve().parents[2]
FIRMWARE_MODEL_DIR = REPO_ROOT / "firmware" / "model"
TARGETS = ("due", "native")
PIO_ENVS = ("due", "dueUSB")


# ----------------------------------------------------------------------------- model file -> image
def load_model_and_id(path):
    """(estimator, model id hex, metadata) of a model file; ModelFileError names the file."""
    from host.model_file import load_model, read_model_document
    estimator, metadata = load_model(path)
    return estimator, read_model_document(path)["model_id"], metadata


def board_image(path):
    """The board's model image of a model file (CommandError naming the file and the limit);
    its notes end with the model-predicted tip error of the host's and the board's inverse."""
    from host.board_model import ExportError, build_image
    from host.board_model.accuracy import predicted_accuracy
    estimator, model_id, _ = load_model_and_id(path)
    try:
        image = build_image(estimator, model_id)
    except ExportError as error:
        raise CommandError(f"{path}: the board cannot run this model: {error}") from None
    image.notes += predicted_accuracy(estimator, image).lines()
    return image


def export_c_source(model_path, out_dir):
    from host.board_model.c_source import write_c_source
    image = board_image(model_path)
    out_dir = out_folder(out_dir)  # made with its parents when missing
    path = write_c_source(image, out_dir, [f"exported from {Path(model_path).name}"])
    return image, path


def describe_image(image) -> list[str]:
    parts = ", ".join(f"{k} {v} B" for k, v in image.part_sizes().items())
    return [f"model {image.model_id.hex()}: {image.clusters} clusters, {image.channels} channels, "
            f"{image.tree_node_count} tree nodes; image {len(image.data)} bytes ({parts})",
            *image.notes]


def cmd_export_model(args):
    image, path = export_c_source(args.model, args.out or FIRMWARE_MODEL_DIR)
    for line in describe_image(image):
        print(line)
    where = ("the due / dueUSB PlatformIO builds" if args.target == "due" else
             "the native build (the virtual Due)")
    print(f"wrote {path}: the compiled-in model of {where} once rebuilt "
          f"({'pio run -e dueUSB -t upload' if args.target == 'due' else 'make firmware'})")


def cmd_flash(args):
    pio = shutil.which("pio") or shutil.which("platformio")
    if pio is None:
        raise CommandError("PlatformIO is not installed (no pio on PATH): install it with "
                           "`python3 -m pip install platformio`, then run host flash again")
    if args.model is not None:
        image, path = export_c_source(args.model, FIRMWARE_MODEL_DIR)
        print(f"exported model {image.model_id.hex()} to {path}")
    command = [pio, "run", "-d", str(REPO_ROOT), "-e", args.env, "-t", "upload"]
    if args.port is not None:
        command += ["--upload-port", args.port]
    print("running: " + " ".join(command), flush=True)
    done = subprocess.run(command)
    if done.returncode != 0:
        raise CommandError(f"pio run failed (exit {done.returncode}); see its output above")
    print("flashed: the board now runs the compiled-in model (a persisted upload was erased "
          "with the flash)")


# ----------------------------------------------------------------------------- opening a board
@contextmanager
def open_rig(args, heartbeat=False, vent_on_exit=False):
    """(client, simulated rig or None) for --port / discovery / --virtual. With --virtual the
    virtual Due carries a simulated robot and tracker (and keeps its flash in --store)."""
    from host.rig.client import RigClient
    from host.rig.connect import open_board_from_args, time_scale_of
    from host.simulated_rig import RobotError
    if args.virtual:
        try:
            rig = simulated_rig_from_args(args, time_scale_of(args), store=getattr(args, "store", None))
        except RobotError as error:
            raise CommandError(str(error)) from None
        with rig:
            client = RigClient(rig.port, timeout=args.timeout, time_scale=rig.time_scale,
                               heartbeat=heartbeat)
            try:
                yield client, rig
            finally:
                if vent_on_exit:
                    client.vent()
                client.close()
    else:
        if getattr(args, "robot", None) is not None:
            raise CommandError("--robot is the simulated rig's robot: use it with --virtual")
        with open_board_from_args(args, heartbeat=heartbeat, vent_on_exit=vent_on_exit) as board:
            yield board.client, None


def add_rig_arguments(parser, virtual_time_scale):
    from host.rig.connect import add_board_arguments
    add_board_arguments(parser, virtual_time_scale=virtual_time_scale)
    parser.add_argument("--store", metavar="FILE", help="with --virtual: the virtual Due's flash "
                        "file, kept across commands (default: none)")


def info_summary(info, model_path=None) -> list[str]:
    from host.rig import rig_pb2
    origin = {rig_pb2.MODEL_NONE: "none", rig_pb2.MODEL_COMPILED_IN: "compiled in",
              rig_pb2.MODEL_UPLOADED: "uploaded (until the next reset)",
              rig_pb2.MODEL_PERSISTED: "uploaded and persisted in flash"}.get(info.model_origin, "?")
    from host.rig.client import PROTOCOL_VERSION
    older = (f" (this host speaks protocol {PROTOCOL_VERSION}: update the firmware)"
             if info.protocol_version < PROTOCOL_VERSION else "")
    lines = [f"board {info.board_id}: firmware {info.firmware_version}, protocol "
             f"{info.protocol_version}{older}, {info.channel_count} channels",
             f"model {info.model_id.hex() or '-'} ({origin}): {info.model_clusters} clusters, "
             f"{info.model_tree_nodes} tree nodes"]
    if info.model_refine_order:
        lines.append(f"  inverse: {info.model_candidates} candidate cluster(s), "
                     f"{info.model_refine_iterations} refinement iterations on the order-"
                     f"{info.model_refine_order} polynomial, quantisation-aware digits "
                     f"{'on' if info.model_quantize else 'off'} (up to "
                     f"{info.quantize_max_channels} channels)")
    if model_path is not None:
        from host.model_file import read_model_document
        wanted = read_model_document(model_path)["model_id"]
        lines.append(f"  {'runs' if info.model_id.hex() == wanted else 'does NOT run'} "
                     f"{model_path} ({wanted})")
    lines.append(f"limits: max digit {list(info.max_digit)}, link timeout {info.link_timeout_ms} ms"
                 + (f" (leased; configured {info.configured_link_timeout_ms} ms)"
                    if info.link_timeout_leased else ""))
    lines.append(f"storage: {'yes, models up to ' + str(info.model_capacity) + ' bytes' if info.persistent_storage else 'none'}; "
                 f"e-stop input {'wired' if info.estop_input else 'none'}; "
                 f"watchdog reset {'yes' if info.watchdog_reset else 'no'}")
    from host.cli.bringup import boot_trajectory_text
    lines.append(f"stored trajectory: {boot_trajectory_text(info)}"
                 + (f" (capacity {info.stored_capacity} points)" if info.stored_capacity else ""))
    return lines


@board_command
def cmd_info(args):
    with open_rig(args) as (client, _):
        info = client.info()
        status = client.status()
    if args.json:
        from google.protobuf.json_format import MessageToDict
        print(json.dumps({"info": MessageToDict(info), "status": MessageToDict(status)}, indent=1))
        return
    for line in info_summary(info, args.model):
        print(line)
    from host.rig import rig_pb2
    print(f"fault: {rig_pb2.FaultCause.Name(status.fault)}; playback "
          f"{rig_pb2.PlaybackState.Name(status.playback)}; outputs {list(status.digits)}")


@board_command
def cmd_upload(args):
    from tqdm import tqdm
    image = board_image(args.model)
    for line in describe_image(image):
        print(line)
    with open_rig(args) as (client, _):
        with tqdm(total=len(image.data), unit="B", unit_scale=True, desc="upload",
                  disable=args.no_progress) as bar:
            info = client.upload_model(image.data, image.model_id, persist=args.persist,
                                       progress=lambda sent, _: bar.update(sent - bar.n))
    for line in info_summary(info):
        print(line)


def add_simulated_rig_arguments(parser, default_time_scale=None):
    """The simulated rig's options (robot, tracker noise, clock), for --virtual and virtual-rig."""
    from host.simulated_rig import DEFAULT_NOISE_MM, DEFAULT_ROBOT, DEFAULT_TIME_SCALE
    group = parser.add_argument_group("simulated rig")
    group.add_argument("--robot", metavar="PACKAGE.MODULE:FUNCTION", default=None,
                       help=f"the simulated robot on the DAC outputs: a callable mapping digits "
                            f"(n x N) to tip positions (n x 3, mm), called in time order "
                            f"(default {DEFAULT_ROBOT}; with memory: host.sim.memory:calibrated_module)")
    group.add_argument("--noise", type=noise_mm, default=DEFAULT_NOISE_MM, metavar="MM",
                       help=f"simulated tracker noise sigma per axis, mm (default {DEFAULT_NOISE_MM})")
    group.add_argument("--dropout", type=_probability, default=0.0, metavar="P",
                       help="chance that a simulated tracker reading is missing (default 0)")
    group.add_argument("--seed", type=int, default=0, help="seed of the tracker noise (default 0)")
    if default_time_scale is not None:
        group.add_argument("--time-scale", type=positive_float, default=DEFAULT_TIME_SCALE,
                           metavar="K", help=f"the board clock runs K times real time (default "
                                             f"{DEFAULT_TIME_SCALE:g}; 1 = real time)")


def _probability(text):
    import argparse
    value = finite_float(text)
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a probability 0..1")
    return value


def simulated_rig_from_args(args, time_scale, store=None, max_runtime_s=3600.0):
    """The SimulatedRig the simulated-rig options describe (not started)."""
    from host.simulated_rig import DEFAULT_ROBOT, SimulatedRig, load_robot
    robot = load_robot(args.robot)
    return SimulatedRig(robot, robot_name=args.robot or DEFAULT_ROBOT, noise_mm=args.noise,
                        time_scale=time_scale, store=store, seed=args.seed,
                        dropout_probability=args.dropout, max_runtime_s=max_runtime_s)


def cmd_virtual_rig(args):
    from host.rig.virtual_due import VirtualDueError
    from host.simulated_rig import RobotError
    from host.tracking.remote import TrackerServer

    socket_path = Path(args.tracker_socket or Path(tempfile.gettempdir()) /
                       f"softarm-rig-{os.getpid()}.tracker")
    if args.link is not None and Path(args.link).exists() and not Path(args.link).is_symlink():
        raise CommandError(f"--link {args.link}: exists and is not a symbolic link")
    try:
        rig = simulated_rig_from_args(args, args.time_scale, store=args.store,
                                      max_runtime_s=args.max_runtime_s)
        rig.start()
    except (RobotError, VirtualDueError) as error:
        raise CommandError(str(error).splitlines()[0]) from None
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    server = TrackerServer(rig.tracker, socket_path)
    try:
        if args.link is not None:
            if Path(args.link).is_symlink():
                os.unlink(args.link)
            os.symlink(rig.port, args.link)
        print(f"port {args.link or rig.port}" + (f" -> {rig.port}" if args.link else ""), flush=True)
        print(f"tracker rig:{socket_path}", flush=True)
        print(f"time scale {args.time_scale:g} (pass --time-scale {args.time_scale:g} with --port); "
              f"robot {rig.robot_name}; store {args.store or 'none'}; Ctrl-C stops it", flush=True)
        while not stop.wait(0.2):
            if rig.virtual_due.returncode is not None:
                raise CommandError(f"the virtual Due exited (code {rig.virtual_due.returncode})")
    finally:
        server.close()
        rig.close()
        if args.link is not None and Path(args.link).is_symlink():
            os.unlink(args.link)


def register(sub):
    """Add the board commands to the `host` subparsers."""
    p = sub.add_parser("export-model", help="compile a model file into the board's compiled-in model",
                       description="Write the model's board image as C++ (compiled_in_model.cpp) "
                       "for the firmware build, after checking the board can run it (channels, one "
                       "tracked point, clusters, tree size, flash budget). Prints what the board "
                       "will evaluate, what of the host model it leaves out, and the model-predicted "
                       "tip error (mean, max) of the host's and the board's inverse on 1,000 "
                       "seeded targets the model reaches.")
    p.add_argument("model", metavar="MODEL", help="a model file (host train)")
    p.add_argument("--target", choices=TARGETS, default="due",
                   help="due: the PlatformIO due / dueUSB builds; native: the native build and its "
                        "virtual Due (both read firmware/model/, the default --out)")
    p.add_argument("--out", metavar="DIR", help=f"where compiled_in_model.cpp goes (default "
                   f"{FIRMWARE_MODEL_DIR.relative_to(REPO_ROOT)})")
    p.set_defaults(func=cmd_export_model)

    p = sub.add_parser("flash", help="build and flash the Due firmware with PlatformIO",
                       description="Export MODEL as the compiled-in model (if given), then `pio run "
                       "-e ENV -t upload`. Flashing erases the board's flash: a persisted model is "
                       "gone and the board runs the compiled-in one.")
    p.add_argument("model", metavar="MODEL", nargs="?", help="a model file to compile in first")
    p.add_argument("--env", choices=PIO_ENVS, default="dueUSB",
                   help="dueUSB: through the native USB port (default); due: the programming port")
    p.add_argument("--port", metavar="PATH", help="upload port (default: PlatformIO finds it)")
    p.set_defaults(func=cmd_flash)

    p = sub.add_parser("upload", help="upload a model to the board at run time (no reflash)",
                       description="Send the model's board image over the protocol in CRC-checked "
                       "chunks into the board's flash; the board checks it whole and swaps it in "
                       "only then. A failed or interrupted upload leaves the old model running.")
    p.add_argument("model", metavar="MODEL", help="a model file (host train)")
    p.add_argument("--persist", action="store_true", help="run this model after every reset too")
    p.add_argument("--no-progress", action="store_true")
    add_rig_arguments(p, virtual_time_scale=1.0)
    p.set_defaults(func=cmd_upload, robot=None, noise=0.0, dropout=0.0, seed=0)

    p = sub.add_parser("info", help="what the board is and runs",
                       description="Board id, firmware and protocol version, the model it runs and "
                       "where that came from (compiled in, uploaded, persisted), limits, fault "
                       "state, the stored trajectory (kind, points, the model it was learned "
                       "with, passes, the error at the kept pass, whether it plays at power-up) "
                       "and the store's capacity.")
    p.add_argument("--model", metavar="MODEL", help="also say whether the board runs this model file")
    p.add_argument("--json", action="store_true", help="print Info and Status as JSON")
    add_rig_arguments(p, virtual_time_scale=1.0)
    p.set_defaults(func=cmd_info, robot=None, noise=0.0, dropout=0.0, seed=0)

    p = sub.add_parser("virtual-rig", help="run a virtual Due with a simulated robot and tracker "
                       "until Ctrl-C, for several commands in a row",
                       description="Start the virtual Due (the firmware core on a pseudo-terminal) "
                       "with a simulated robot on its DAC outputs and a simulated tracker on the "
                       "robot's tip, and keep it up: other commands connect with --port (the "
                       "printed port, or --link) and --tracker rig:SOCKET. The board keeps its "
                       "flash (uploaded models, the boot trajectory) in --store across restarts.")
    add_simulated_rig_arguments(p, default_time_scale=True)
    p.add_argument("--store", metavar="FILE", help="the board's flash file (created when missing; "
                   "default: no persistent storage)")
    p.add_argument("--link", metavar="PATH", help="also make PATH a symbolic link to the port, "
                   "e.g. /tmp/rig0, so commands can name it")
    p.add_argument("--tracker-socket", metavar="PATH", help="where the tracker is served "
                   "(default: a file in the temporary directory, printed)")
    p.add_argument("--max-runtime-s", type=positive_float, default=86400.0, metavar="S",
                   help="the virtual Due exits by itself after S real seconds (default 86400)")
    p.set_defaults(func=cmd_virtual_rig)
