"""Exceptions of the rig client, and the readable meaning of every board error code and of every
model check the board can fail an upload on."""

from __future__ import annotations

from host.firmware_constants import MAX_CHANNELS, MAX_MODEL_CLUSTERS
from host.rig import rig_pb2

# One sentence per rig.ErrorCode (proto/rig.proto); tests check that none is missing.
ERROR_MEANINGS = {
    rig_pb2.OK: "no error",
    rig_pb2.ERR_CRC: "the board received a frame whose CRC did not match",
    rig_pb2.ERR_DECODE: "the board could not decode the frame as a request",
    rig_pb2.ERR_OVERSIZE: "the frame was longer than the board's receive buffer",
    rig_pb2.ERR_INVALID: "the request's arguments are invalid",
    rig_pb2.ERR_FAULT: "the board is in the latched fault state (send clear_fault first)",
    rig_pb2.ERR_NO_MODEL: "set target needs a loaded model and the board has none",
    rig_pb2.ERR_NO_TRAJECTORY: (
        "play needs a loaded trajectory (play_stored a stored one, store_trajectory a loaded "
        "one) and the board has none"),
    rig_pb2.ERR_BUSY: "refused while a trajectory is playing or paused (stop or vent first)",
    rig_pb2.ERR_UNSUPPORTED: "the board does not know this request (older firmware?)",
    rig_pb2.ERR_STORAGE: "the board has no persistent storage, or writing its flash failed",
    rig_pb2.ERR_MODEL_REJECTED: "the uploaded model failed one of the board's checks",
    rig_pb2.ERR_STORE_OCCUPIED: (
        "the board stores a learned (digit) trajectory: replace it explicitly or clear it first"),
}

# One sentence per rig.ModelCheck: why the board refused an uploaded model
# (Response.model_check with ERR_MODEL_REJECTED); tests check that none is missing.
MODEL_CHECK_MEANINGS = {
    rig_pb2.MODEL_CHECK_OK: "every check passed",
    rig_pb2.MODEL_CHECK_HEADER: (
        "the image's header is wrong (magic, format version, header size or length): "
        "is it a file host export-model wrote?"),
    rig_pb2.MODEL_CHECK_TOO_LARGE: (
        "the image is longer than the board can hold (Info.model_capacity)"),
    rig_pb2.MODEL_CHECK_CRC: (
        "the CRC-32 of the whole image differs from the one the upload began with"),
    rig_pb2.MODEL_CHECK_CHUNK_CRC: (
        "a chunk's CRC-32 did not match, as sent or as read back from the flash"),
    rig_pb2.MODEL_CHECK_ID: (
        "the model id the upload began with differs from the id in the image's header"),
    rig_pb2.MODEL_CHECK_INCOMPLETE: (
        "the commit came before every byte arrived, or no upload was begun"),
    rig_pb2.MODEL_CHECK_CHANNELS: (
        f"the model's channel count is 0, above {MAX_CHANNELS}, or not the board's channel count"),
    rig_pb2.MODEL_CHECK_CLUSTERS: f"the model's cluster count is 0 or above {MAX_MODEL_CLUSTERS}",
    rig_pb2.MODEL_CHECK_TREE: (
        "the classification tree is malformed (node counts, a feature, a child index or a "
        "leaf class)"),
    rig_pb2.MODEL_CHECK_BOUNDS: (
        "a cluster's input bounds are not finite, have the lower above the upper, or leave "
        "0..255"),
    rig_pb2.MODEL_CHECK_COEFFICIENTS: (
        "a gain, offset, scaling or polynomial weight is not a finite number"),
    rig_pb2.MODEL_CHECK_OPTIONS: (
        "the refinement order, candidate count or iteration count is out of range"),
    rig_pb2.MODEL_CHECK_LIMITS: (
        "the model was trained on digits above the board's limits (raise them with "
        "set_limits, or train within them)"),
}


def _describe(enum, meanings: dict, code: int, what: str) -> str:
    try:
        name = enum.Name(code)
    except ValueError:
        return f"{what} {code} (unknown to this host version)"
    return f"{name} ({meanings.get(code, 'no description')})"


def describe_error(code: int) -> str:
    """'ERR_NAME (meaning)' for a board error code, also for codes newer than this host."""
    return _describe(rig_pb2.ErrorCode, ERROR_MEANINGS, code, "error code")


def describe_model_check(check: int) -> str:
    """'MODEL_CHECK_NAME (meaning)' for a model check, also for checks newer than this host."""
    return _describe(rig_pb2.ModelCheck, MODEL_CHECK_MEANINGS, check, "model check")


class RigException(Exception):
    """Base of everything the rig client raises."""


class RigError(RigException):
    """The board answered a request with an error code (and, for a refused model upload, the
    model check that failed)."""

    def __init__(self, request: str, code: int, model_check: int = rig_pb2.MODEL_CHECK_OK) -> None:
        self.request = request
        self.code = code
        self.model_check = model_check
        message = f"board refused {request}: {describe_error(code)}"
        if model_check != rig_pb2.MODEL_CHECK_OK:
            message += f": {describe_model_check(model_check)}"
        super().__init__(message)

    @property
    def code_name(self) -> str:
        try:
            return rig_pb2.ErrorCode.Name(self.code)
        except ValueError:
            return str(self.code)


class RigFrameError(RigException):
    """The board reported a frame it could not take as a request (CRC, decode, size).

    request names the request when the board's FrameError carried its seq; None when the
    error could not be attributed (the request may never have arrived whole).
    """

    def __init__(self, code: int, bad_frames: int, request: str | None = None) -> None:
        self.code = code
        self.bad_frames = bad_frames
        self.request = request
        what = f"the {request} request" if request else "a frame"
        super().__init__(
            f"board rejected {what}: {describe_error(code)}; {bad_frames} bad frame(s) since boot"
        )


class RigLinkError(RigException):
    """The link to the board failed: port problems, corrupt or undecodable board frames."""


class RigTimeoutError(RigLinkError):
    """No answer from the board in time."""


class RigPortBusy(RigLinkError):
    """Another process holds the port (RigClient locks it): its control socket
    (host.rig.control) reaches the board through it."""

    def __init__(self, message: str, port: str) -> None:
        super().__init__(message)
        self.port = port


class BoardStopped(RigException):
    """The board stopped what the host was doing by itself: a fault (the e-stop input, an estop
    request from anywhere, bad frames) or a link loss."""
