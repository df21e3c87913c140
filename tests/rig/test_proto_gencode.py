"""host/rig/rig_pb2.py is generated from proto/rig.proto and committed; these tests fail when
the two drift apart. Regenerate with (from the repository root, Debian's protoc 3.21):

    protoc -Iproto --python_out=host/rig proto/rig.proto

protoc 3.21 gencode runs on every protobuf runtime from 4.21 to 7.x, so it is the one used.
"""

import re
import shutil
import subprocess
from pathlib import Path

import pytest
from build_required import missing
from google.protobuf import descriptor_pb2

from host.rig import rig_pb2

ROOT = Path(__file__).resolve().parents[2]
PROTO_DIR = ROOT / "proto"
COMMITTED = ROOT / "host" / "rig" / "rig_pb2.py"
GENCODE_PROTOC = "3.21."


def protoc():
    path = shutil.which("protoc")
    if path is None:
        missing("protoc not installed (Debian's protobuf-compiler: scripts/setup installs it)")
    return path


def test_committed_descriptor_matches_proto(tmp_path):
    """Version-independent: the schema inside rig_pb2.py equals what protoc makes of rig.proto."""
    out = tmp_path / "rig.desc"
    subprocess.run([protoc(), f"-I{PROTO_DIR}", f"--descriptor_set_out={out}", "rig.proto"],
                   check=True, cwd=PROTO_DIR)
    fresh = descriptor_pb2.FileDescriptorSet.FromString(out.read_bytes()).file[0]
    for message in fresh.message_type:  # protoc strips json_name from gencode; rig.proto has
        for field in message.field:     # no nested messages
            field.ClearField("json_name")
    committed = descriptor_pb2.FileDescriptorProto.FromString(rig_pb2.DESCRIPTOR.serialized_pb)
    assert committed == fresh, "host/rig/rig_pb2.py is stale: regenerate it (see module docstring)"


def test_committed_gencode_is_byte_identical(tmp_path):
    version = subprocess.run([protoc(), "--version"], capture_output=True, text=True).stdout
    if GENCODE_PROTOC not in version:
        pytest.skip(f"byte comparison needs protoc {GENCODE_PROTOC}x, found {version.strip()}")
    subprocess.run([protoc(), f"-I{PROTO_DIR}", f"--python_out={tmp_path}", "rig.proto"],
                   check=True, cwd=PROTO_DIR)
    assert (tmp_path / "rig_pb2.py").read_text() == COMMITTED.read_text()


def test_options_bounds_match_client_constants():
    """The client chunks waypoints and checks channel counts by the nanopb bounds."""
    from host.rig import client

    options = (PROTO_DIR / "rig.options").read_text()
    bounds = dict(re.findall(r"^(rig\.\S+)\s+max_count:(\d+)", options, re.M))
    assert int(bounds["rig.LoadTrajectory.waypoints"]) == client.WAYPOINTS_PER_CHUNK
    assert int(bounds["rig.SetDigits.digits"]) == client.MAX_CHANNELS
    sizes = dict(re.findall(r"^(rig\.\S+)\s+max_size:(\d+)", options, re.M))
    assert int(sizes["rig.ModelChunk.data"]) == client.MODEL_CHUNK


def test_the_hosts_protocol_version_is_the_firmwares():
    import re
    from pathlib import Path

    from host.rig.client import PROTOCOL_VERSION
    config = (Path(__file__).resolve().parents[2] / "firmware" / "lib" / "rig_core" / "include"
              / "rig" / "config.hpp").read_text()
    firmware = int(re.search(r"kProtocolVersion = (\d+);", config).group(1))
    assert PROTOCOL_VERSION == firmware == 2
