"""The host side of the rig protocol (proto/rig.proto): framing, client, virtual Due launcher.

Knows nothing of the learning code; it moves digits and targets to a board and back.
"""

from host.rig.client import RigClient
from host.rig.dac_tap import DacTap, Latch
from host.rig.errors import RigError, RigException, RigFrameError, RigLinkError, RigTimeoutError
from host.rig.virtual_due import VirtualDue, VirtualDueNotBuilt, find_binary

__all__ = [
    "DacTap", "Latch", "RigClient", "RigError", "RigException", "RigFrameError",
    "RigLinkError", "RigTimeoutError", "VirtualDue", "VirtualDueNotBuilt", "find_binary",
]
