"""The local control socket of the process that holds a rig port, so that a second terminal can
always stop the arm.

`RigClient` locks its port (one reader per port), so `host estop` in another terminal cannot
open it while `host play` or `host acquire` runs. The holder therefore serves a Unix socket
beside the port, from a thread of its own (a busy main thread cannot block it):

    $XDG_RUNTIME_DIR/softarm/<port name>.sock, else /tmp/softarm-<uid>/<port name>.sock

(the folder mode 0700 and owned by the user, the socket 0600; only the same user, or root, is
served). <port name> is the port's real path under /dev with / as - (`ttyACM0`, `pts-5`), so a
symbolic link (`/tmp/rig0`) and its target name the same socket. One request per connection,
one JSON line each way:

    {"command": "estop" | "vent" | "status"}
    {"ok": true, "pid": HOLDER, "port": PATH, "info": BASE64, "status": BASE64}   (rig.Info, rig.Status)
    {"ok": false, "pid": HOLDER, "error": "one line"}

estop and vent are sent to the board at once and answered after the board answered; then the
holder's `on_stop` (host.rig.valve_session) stops the command that holds the port. A client
(`request`) waits CONTROL_TIMEOUT_S for the answer: a holder that does not answer in time is
reported, never bypassed (the hardware e-stop input, pin 7 on the Due, is the guarantee).
"""
from __future__ import annotations

import base64
import json
import os
import socket
import stat
import struct
import threading
import time
from pathlib import Path
from typing import Callable

CONTROL_TIMEOUT_S = 0.2   # how long a second terminal waits for the holder's answer
COMMANDS = ("estop", "vent", "status")
_REQUEST_LIMIT = 4096      # bytes of one request line
_HANDLER_TIMEOUT_S = 2.0   # how long the holder waits for a request line on a connection


class ControlError(Exception):
    """The control socket cannot be used: none is served, or the holder did not answer."""


class NoHolder(ControlError):
    """No process serves the port's control socket (none, or it died)."""


class HolderSilent(ControlError):
    """The holder accepted the request but did not answer within the timeout."""


def port_name(port_path) -> str:
    """The name the control socket is called by: the real path under /dev, / as -."""
    real = os.path.realpath(str(port_path))
    if real.startswith("/dev/"):
        real = real[len("/dev/"):]
    return real.strip("/").replace("/", "-") or "port"


def control_folder() -> Path:
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    if runtime and Path(runtime).is_dir():
        return Path(runtime) / "softarm"
    return Path("/tmp") / f"softarm-{os.getuid()}"


_SOCKET_PATH_MAX = 100  # sun_path holds 108 bytes


def socket_path(port_path) -> Path:
    path = control_folder() / f"{port_name(port_path)}.sock"
    if len(str(path).encode()) > _SOCKET_PATH_MAX:  # a port deep in a folder tree: a short name
        import hashlib
        name = port_name(port_path)
        path = control_folder() / f"{name[:24]}-{hashlib.sha1(name.encode()).hexdigest()[:16]}.sock"
    return path


def _private_folder(folder: Path) -> None:
    """Create the folder 0700, or check that an existing one is ours and closed to others."""
    try:
        folder.mkdir(mode=0o700, parents=True)
    except FileExistsError:
        pass
    info = folder.lstat()
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid():
        raise ControlError(f"{folder}: not a folder of this user; the control socket is not served")
    if info.st_mode & 0o077:
        os.chmod(folder, 0o700)


def _encode(message) -> str:
    return base64.b64encode(message.SerializeToString()).decode("ascii")


def _peer_uid(connection: socket.socket) -> int:
    credentials = connection.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
    return struct.unpack("3i", credentials)[2]


class ControlServer:
    """Serves `client`'s board on the port's control socket until close().

    `on_stop(command, requester_pid)` is called (from the server's thread) after an estop or a
    vent reached the board, so that the command holding the port stops as well."""

    def __init__(self, client, port_path: str):
        self.client = client
        self.path = socket_path(port_path)
        self.on_stop: Callable[[str, int | None], None] | None = None
        _private_folder(self.path.parent)
        if self.path.exists() or self.path.is_symlink():
            # The port's exclusive lock is ours, so a socket left here is a dead holder's.
            self.path.unlink()
        self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            self._socket.bind(str(self.path))
            os.chmod(self.path, 0o600)
            self._socket.listen(4)
        except OSError:
            self._socket.close()
            raise
        self._inode = self.path.stat().st_ino
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._serve, name=f"rig-control {self.path.name}",
                                        daemon=True)
        self._thread.start()

    def close(self) -> None:
        if self._closed.is_set():
            return
        self._closed.set()
        try:
            self._socket.shutdown(socket.SHUT_RDWR)  # wakes accept()
        except OSError:
            pass
        self._socket.close()
        if self._thread is not threading.current_thread():
            self._thread.join(_HANDLER_TIMEOUT_S + 1)
        try:  # only our own socket: a later holder may have bound the path meanwhile
            if self.path.stat().st_ino == self._inode:
                self.path.unlink()
        except OSError:
            pass

    def _serve(self) -> None:
        while not self._closed.is_set():
            try:
                connection, _ = self._socket.accept()
            except OSError:
                return
            with connection:
                try:
                    self._handle(connection)
                except OSError:
                    pass  # the requester went away: nothing to answer

    def _handle(self, connection: socket.socket) -> None:
        uid = _peer_uid(connection)
        if uid not in (os.getuid(), 0):
            self._reply(connection, {"ok": False, "error": f"uid {uid} may not control this rig"})
            return
        connection.settimeout(_HANDLER_TIMEOUT_S)
        data = b""
        while not data.endswith(b"\n") and len(data) < _REQUEST_LIMIT:
            chunk = connection.recv(_REQUEST_LIMIT)
            if not chunk:
                break
            data += chunk
        try:
            request = json.loads(data.decode("utf-8"))
            command = request["command"]
            requester = request.get("pid")
        except (ValueError, KeyError, TypeError):
            self._reply(connection, {"ok": False, "error": "not a control request (one JSON line "
                                                           "with a command)"})
            return
        if command not in COMMANDS:
            self._reply(connection, {"ok": False, "error": f"unknown command {command!r} (one of "
                                                           f"{', '.join(COMMANDS)})"})
            return
        try:
            if command == "estop":
                self.client.estop()
            elif command == "vent":
                self.client.vent()
            info, status = self.client.info(), self.client.status()
        except Exception as error:  # noqa: BLE001 - whatever failed, the requester must hear it
            self._reply(connection, {"ok": False, "error": f"{command} failed: "
                                     + "; ".join(str(error).splitlines())})
            return
        self._reply(connection, {"ok": True, "info": _encode(info), "status": _encode(status)})
        if command != "status" and self.on_stop is not None:
            self.on_stop(command, requester if isinstance(requester, int) else None)

    def _reply(self, connection: socket.socket, answer: dict) -> None:
        answer = dict(answer, pid=os.getpid(), port=self.client.port_path)
        connection.sendall((json.dumps(answer) + "\n").encode("utf-8"))


def request(port_path, command: str, timeout_s: float = CONTROL_TIMEOUT_S) -> dict:
    """Send one command to the holder of port_path; its answer, with `info` and `status` as
    rig.Info and rig.Status. NoHolder when no process serves the socket, HolderSilent when the
    holder does not answer within timeout_s, ControlError when it answers that it failed."""
    from host.rig import rig_pb2
    if command not in COMMANDS:
        raise ValueError(f"command must be one of {', '.join(COMMANDS)}, got {command!r}")
    path = socket_path(port_path)
    deadline = time.monotonic() + timeout_s
    connection = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        connection.settimeout(timeout_s)
        try:
            connection.connect(str(path))
        except (FileNotFoundError, ConnectionRefusedError):
            raise NoHolder(f"no process serves {path}") from None
        except socket.timeout:
            raise HolderSilent(f"{path}: the holder did not accept within "
                               f"{timeout_s * 1e3:.0f} ms") from None
        connection.sendall((json.dumps({"command": command, "pid": os.getpid()}) + "\n").encode())
        data = b""
        while not data.endswith(b"\n"):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise HolderSilent(f"{path}: no answer within {timeout_s * 1e3:.0f} ms")
            connection.settimeout(remaining)
            try:
                chunk = connection.recv(65536)
            except socket.timeout:
                raise HolderSilent(f"{path}: no answer within {timeout_s * 1e3:.0f} ms") from None
            if not chunk:
                raise HolderSilent(f"{path}: the holder closed the connection without answering")
            data += chunk
    finally:
        connection.close()
    answer = json.loads(data.decode("utf-8"))
    if not answer.get("ok"):
        raise ControlError(f"the process holding {answer.get('port', port_path)} (pid "
                           f"{answer.get('pid')}): {answer.get('error')}")
    for key, kind in (("info", rig_pb2.Info), ("status", rig_pb2.Status)):
        message = kind()
        message.ParseFromString(base64.b64decode(answer[key]))
        answer[key] = message
    return answer
