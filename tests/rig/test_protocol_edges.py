"""The protocol's edge cases on the virtual Due, byte for byte over its pseudo-terminal
(proto/README.md, "Edge cases"): where nanopb on the board refuses what protobuf-python parses,
seq 0 and empty payloads, frames glued onto garbage, partial frames across real seconds, a second
writer on the port, and the virtual Due's flash and e-stop input (firmware/sim/README.md).
tests/firmware/test_board_protocol_edges.cpp proves the same board core on a simulated clock.
"""

import subprocess
import time

import pytest
import serial

from host.rig import rig_pb2
from host.rig.client import RigClient
from host.rig.errors import RigError, RigFrameError, RigLinkError
from host.rig.framing import FrameDecoder, FramingError, encode_frame

STORE_BYTES = 1024 * 256  # rig::kStorePages pages of 256 bytes


def varint(value):
    out = bytearray()
    while True:
        byte, value = value & 0x7F, value >> 7
        out.append(byte | (0x80 if value else 0))
        if not value:
            return bytes(out)


def tag(field, wire_type):
    return varint(field << 3 | wire_type)


def varint_field(field, value):
    return tag(field, 0) + varint(value)


def bytes_field(field, body):
    return tag(field, 2) + varint(len(body)) + body


GET_STATUS = bytes_field(20, b"")


class RawLink:
    """The pty as a bare byte pipe: what a client sees before any matching or discarding."""

    def __init__(self, path):
        self.port = serial.Serial(path, timeout=0.05)
        self.port.reset_input_buffer()
        self.decoder = FrameDecoder()

    def send(self, data):
        self.port.write(data)
        self.port.flush()

    def receive(self, count, timeout=2.0):
        """The next `count` board messages (FramingError for a bad board frame)."""
        items = []
        deadline = time.monotonic() + timeout
        while len(items) < count and time.monotonic() < deadline:
            for item in self.decoder.feed(self.port.read(256)):
                items.append(item if isinstance(item, FramingError)
                             else rig_pb2.BoardMessage.FromString(item))
        assert len(items) >= count, f"got {len(items)} of {count} board messages: {items}"
        return items[:count]

    def quiet(self, seconds):
        """Every message that arrives within `seconds`."""
        items = []
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            items += [rig_pb2.BoardMessage.FromString(i) for i in self.decoder.feed(self.port.read(256))]
        return items

    def close(self):
        self.port.close()


@pytest.fixture
def raw(start_rig):
    rig = start_rig(connect=False)
    link = RawLink(rig.due.pty_path)
    link.send(b"\x00")
    yield link
    link.close()


# ---------------------------------------------------------------- nanopb is stricter


STRICT_CASES = {
    # what: (payload, what protobuf-python makes of it)
    "seq as fixed32": (tag(1, 5) + bytes([7, 0, 0, 0]) + GET_STATUS,
                       lambda r: r.seq == 0 and r.HasField("get_status")),
    "seq over 32 bits": (varint_field(1, 2**32 + 7) + GET_STATUS,
                         lambda r: r.seq == 7 and r.HasField("get_status")),
    "a digit over 32 bits": (varint_field(1, 21) + bytes_field(11, varint_field(1, 2**32 + 5)),
                             lambda r: list(r.set_digits.digits) == [5]),
    "nine digits": (varint_field(1, 23) + bytes_field(11, bytes_field(1, bytes([1] * 9))),
                    lambda r: len(r.set_digits.digits) == 9),
    "a 17-byte model id": (varint_field(1, 24) + bytes_field(30, bytes_field(3, bytes(17))),
                           lambda r: len(r.model_begin.model_id) == 17),
    "a float as a varint": (varint_field(1, 26) + bytes_field(12, varint_field(1, 5)),
                            lambda r: r.HasField("set_target") and r.set_target.x == 0),
    "an unknown group": (varint_field(1, 27) + tag(45, 3) + tag(45, 4) + GET_STATUS,
                         lambda r: r.seq == 27 and r.HasField("get_status")),
    # every enum is one unsigned byte on both boards (rig.options enum_intsize): nanopb refuses
    # a number that does not fit, the same on the Due and the virtual Due
    "a shape of 256": (varint_field(1, 29) + bytes_field(16, varint_field(1, 256)),
                       lambda r: r.load_trajectory.shape == 256),
}


@pytest.mark.parametrize("shape", [4, 255])
def test_an_unnamed_shape_that_fits_the_enum_is_invalid(raw, shape):
    raw.send(encode_frame(varint_field(1, 30) + bytes_field(16, varint_field(1, shape))))
    answer = raw.receive(1)[0].response
    assert answer.seq == 30 and answer.error == rig_pb2.ERR_INVALID


@pytest.mark.parametrize("what", sorted(STRICT_CASES))
def test_the_board_refuses_what_protobuf_python_parses(rig, what):
    payload, python_reads = STRICT_CASES[what]
    assert python_reads(rig_pb2.Request.FromString(payload))  # protobuf-python takes it
    client = rig.client
    client.set_digits([9, 9, 9])
    client.send_raw(encode_frame(payload))
    assert client.wait_frame_error(timeout=1.0).error == rig_pb2.ERR_DECODE  # nanopb does not
    assert list(client.status().digits) == [9, 9, 9]


# ---------------------------------------------------------------- seq 0, no body, empty payload


def test_seq_zero_and_an_empty_payload_are_answered_under_seq_zero(raw):
    raw.send(encode_frame(GET_STATUS))  # Request{get_status}: seq 0
    answer = raw.receive(1)[0].response
    assert answer.seq == 0 and answer.error == rig_pb2.OK and answer.HasField("status")
    raw.send(encode_frame(b""))  # the empty payload is Request{}: seq 0, no body
    answer = raw.receive(1)[0].response
    assert answer.seq == 0 and answer.error == rig_pb2.ERR_UNSUPPORTED
    assert answer.WhichOneof("body") is None
    raw.send(encode_frame(varint_field(1, 5)))  # a seq and no body
    answer = raw.receive(1)[0].response
    assert (answer.seq, answer.error) == (5, rig_pb2.ERR_UNSUPPORTED)


def test_a_client_discards_an_answer_under_seq_zero(rig):
    client = rig.client
    client.send_raw(encode_frame(GET_STATUS))
    client.heartbeat()  # answered after the seq-0 answer: that one was read and discarded
    assert client.discarded_responses == 1


# ---------------------------------------------------------------- frames glued onto garbage


def test_a_frame_glued_onto_an_oversize_run_is_lost_and_a_zero_in_front_saves_it(raw):
    request = encode_frame(rig_pb2.Request(seq=5, get_status=rig_pb2.GetStatus()).SerializeToString())
    raw.send(b"A" * 400 + request)
    error = raw.receive(1)[0]
    assert error.frame_error.error == rig_pb2.ERR_OVERSIZE and error.frame_error.seq == 0
    assert raw.quiet(0.3) == []  # no answer: the request went down with the run
    raw.send(b"A" * 400 + b"\x00" + request)
    error, answer = raw.receive(2)
    assert error.frame_error.error == rig_pb2.ERR_OVERSIZE
    assert answer.response.seq == 5 and answer.response.HasField("status")


def test_a_partial_frame_waits_across_real_seconds(start_rig):
    rig = start_rig(time_scale=1000, connect=False)  # one real second is 1000 board seconds
    raw = RawLink(rig.due.pty_path)
    request = encode_frame(rig_pb2.Request(seq=6, set_digits=rig_pb2.SetDigits(digits=[7, 8, 9]))
                           .SerializeToString())
    raw.send(request[:4])
    assert raw.quiet(1.0) == []
    raw.send(request[4:])
    answer = raw.receive(1)[0].response
    assert answer.seq == 6 and list(answer.digits.digits) == [7, 8, 9]
    raw.close()


# ---------------------------------------------------------------- several writers


def test_a_second_client_cannot_open_the_port(rig):
    with pytest.raises(RigLinkError, match="cannot open rig port"):
        RigClient(rig.due.pty_path, timeout=0.5)
    assert rig.client.heartbeat() is None  # the first one is unharmed


def test_a_writer_beside_the_client_spoils_the_clients_next_frame(rig):
    client = rig.client
    client.set_digits([4, 5, 6])
    other = serial.Serial(rig.due.pty_path, timeout=0.1, exclusive=False)  # no lock taken
    half = encode_frame(rig_pb2.Request(seq=1, vent=rig_pb2.Vent()).SerializeToString())[:3]
    other.write(half)  # another program's half frame, then the client's whole one
    other.flush()
    client.timeout = 0.5
    with pytest.raises(RigFrameError):  # glued together: one bad frame, no answer
        client.set_digits([40, 50, 60])
    assert list(client.status().digits) == [4, 5, 6]  # the next frame is fine; nothing moved
    other.close()


# ---------------------------------------------------------------- the virtual Due's flash and e-stop


def test_without_a_store_the_flash_lives_in_memory(rig):
    info = rig.client.info()
    assert not info.persistent_storage and info.model_capacity == 125_440
    with pytest.raises(RigError, match="ERR_STORAGE"):
        rig.client.load_trajectory("waypoints", waypoints=[(0.0, 0.0, -170.0)], start_at_boot=True)


def test_a_store_file_is_a_256_kb_flash_image(start_rig, tmp_path, virtual_due_binary):
    store = tmp_path / "flash.bin"
    rig = start_rig(store=store)
    info = rig.client.info()
    assert info.persistent_storage and info.model_capacity == 125_440
    assert store.stat().st_size == STORE_BYTES
    assert store.read_bytes() == b"\xff" * STORE_BYTES  # created erased
    wrong = tmp_path / "short.bin"
    wrong.write_bytes(b"\xff" * 1000)
    result = subprocess.run([str(virtual_due_binary), "--store", str(wrong), "--max-runtime-s", "5"],
                            capture_output=True, text=True, timeout=10)
    assert result.returncode == 2
    assert f"--store {wrong}: 1000 bytes, not a flash image of {STORE_BYTES} bytes" in result.stderr


def wait_for_fault(client, fault, timeout=2.0):
    deadline = time.monotonic() + timeout
    while (status := client.status()).fault != fault:
        assert time.monotonic() < deadline, f"fault {status.fault}, expected {fault}"
        time.sleep(0.02)
    return status


def test_the_estop_file_is_the_estop_input(start_rig, tmp_path):
    estop = tmp_path / "estop"
    rig = start_rig(extra_args=["--estop-file", str(estop)])
    client = rig.client
    assert client.info().estop_input
    client.set_digits([20, 20, 20])
    estop.touch()
    status = wait_for_fault(client, rig_pb2.FAULT_ESTOP)
    assert status.estop_input and list(status.digits) == [0, 0, 0]
    with pytest.raises(RigError, match="ERR_FAULT"):
        client.clear_fault()  # refused while the input is active
    estop.unlink()
    deadline = time.monotonic() + 2.0
    while client.status().estop_input:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    assert client.clear_fault().fault == rig_pb2.FAULT_NONE


def test_an_estop_held_at_boot_keeps_the_boot_trajectory_still(start_rig, tmp_path):
    store, estop = tmp_path / "flash.bin", tmp_path / "estop"
    first = start_rig(store=store)
    first.client.load_trajectory("waypoints", waypoints=[(60.8, 0.0, -159.6)], dwell_ms=60000,
                                 start_at_boot=True)
    first.client.close()
    first.client = None
    first.due.stop()
    estop.touch()
    second = start_rig(store=store, extra_args=["--estop-file", str(estop)])
    status = second.client.status()
    second.tap.wait_for(lambda latch: True, timeout=2.0)  # the boot's latch is in
    assert status.fault == rig_pb2.FAULT_ESTOP and status.playback == rig_pb2.PLAYBACK_IDLE
    assert status.point_count == 1 and list(status.digits) == [0, 0, 0]
    assert all(latch.codes == (0,) * 8 for latch in second.tap.latches())
