"""RigClient against a scripted fake board on a pseudo-terminal (no firmware needed)."""

import math
import os
import select
import threading
import tty

import pytest

from host.rig import rig_pb2
from host.rig.client import FRAME_ERRORS_KEPT, RigClient
from host.rig.errors import (
    ERROR_MEANINGS,
    RigError,
    RigFrameError,
    RigLinkError,
    RigTimeoutError,
    describe_error,
)
from host.rig.framing import FrameDecoder, encode_frame


class FakeBoard:
    """Answers each decoded Request with handler(request) -> list of BoardMessage or bytes."""

    def __init__(self, handler):
        self.handler = handler
        self.requests = []
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self):
        decoder = FrameDecoder()
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.02)
            if not ready:
                continue
            for payload in decoder.feed(os.read(self._master, 4096)):
                request = rig_pb2.Request.FromString(payload)
                self.requests.append(request)
                for item in self.handler(request):
                    data = item if isinstance(item, bytes) else encode_frame(item.SerializeToString())
                    os.write(self._master, data)

    def close(self):
        self._stop.set()
        self._thread.join()
        os.close(self._master)
        os.close(self._slave)


def answer(request, **body):
    return rig_pb2.BoardMessage(response=rig_pb2.Response(seq=request.seq, **body))


def ok(request):
    return [answer(request)]


@pytest.fixture
def fake_board():
    boards = []

    def make(handler=ok):
        board = FakeBoard(handler)
        boards.append(board)
        return board

    yield make
    for board in boards:
        board.close()


def test_info_round_trip_and_sequence_numbers(fake_board):
    board = fake_board(lambda r: [answer(r, info=rig_pb2.Info(board_id="fake", channel_count=3))])
    client = RigClient(board.path, timeout=1.0)
    assert client.info().board_id == "fake"
    assert client.info().channel_count == 3
    assert [r.seq for r in board.requests] == [1, 2]
    assert all(r.WhichOneof("body") == "get_info" for r in board.requests)
    client.close()


def test_sequence_number_skips_zero_on_wrap(fake_board):
    client = RigClient(fake_board().path)
    client._seq = 0xFFFFFFFF
    assert client._next_seq() == 1
    client.close()


def test_telemetry_is_queued_and_stale_responses_skipped(fake_board):
    def handler(request):
        telemetry = [
            rig_pb2.BoardMessage(telemetry=rig_pb2.Telemetry(
                uptime_ms=100 + i, point_reached=rig_pb2.PointReached(index=i)))
            for i in range(2)
        ]
        stale = rig_pb2.BoardMessage(response=rig_pb2.Response(seq=request.seq + 1000))
        status = answer(request, status=rig_pb2.Status(uptime_ms=555, digits=[1, 2, 3]))
        return telemetry + [stale, status]

    client = RigClient(fake_board(handler).path)
    status = client.status()
    assert status.uptime_ms == 555 and list(status.digits) == [1, 2, 3]
    assert client.stale_responses == 1
    assert [t.point_reached.index for t in client.drain_telemetry()] == [0, 1]
    assert client.drain_telemetry() == []
    client.close()


def test_board_error_is_raised_with_code_name_and_meaning(fake_board):
    client = RigClient(fake_board(lambda r: [answer(r, error=rig_pb2.ERR_NO_MODEL)]).path)
    with pytest.raises(RigError) as caught:
        client.set_target(1.0, 2.0, 3.0)
    assert caught.value.code == rig_pb2.ERR_NO_MODEL
    assert caught.value.code_name == "ERR_NO_MODEL"
    assert str(caught.value) == (
        "board refused set_target: ERR_NO_MODEL "
        "(set target needs a loaded model and the board has none)"
    )
    client.close()


def test_every_error_code_has_a_meaning():
    for code in rig_pb2.ErrorCode.values():
        assert code in ERROR_MEANINGS
    assert "unknown" in describe_error(999)


def test_silent_board_times_out(fake_board):
    client = RigClient(fake_board(lambda r: []).path, timeout=0.2)
    with pytest.raises(RigTimeoutError, match=r"no answer to heartbeat \(seq 1\)"):
        client.heartbeat()
    client.close()


def test_frame_error_without_answer_is_reported(fake_board):
    frame_error = rig_pb2.BoardMessage(
        frame_error=rig_pb2.FrameError(error=rig_pb2.ERR_CRC, bad_frames=4))
    client = RigClient(fake_board(lambda r: [frame_error]).path, timeout=0.2)
    with pytest.raises(RigFrameError, match="ERR_CRC.*4 bad frame"):
        client.status()
    assert len(client.frame_errors) == 1
    client.close()


def test_frame_error_naming_our_seq_is_raised_at_once(fake_board):
    def handler(request):
        return [rig_pb2.BoardMessage(frame_error=rig_pb2.FrameError(
            error=rig_pb2.ERR_DECODE, bad_frames=1, seq=request.seq))]

    client = RigClient(fake_board(handler).path, timeout=30.0)
    with pytest.raises(RigFrameError, match="rejected the set_digits request: ERR_DECODE"):
        client.set_digits([1, 2, 3])  # raised long before the 30 s timeout
    client.close()


def test_frame_error_before_a_good_answer_does_not_lose_the_answer(fake_board):
    frame_error = rig_pb2.BoardMessage(frame_error=rig_pb2.FrameError(error=rig_pb2.ERR_DECODE))
    client = RigClient(fake_board(lambda r: [frame_error, answer(r)]).path)
    assert client.heartbeat().error == rig_pb2.OK
    assert client.frame_errors[0].error == rig_pb2.ERR_DECODE
    client.close()


def test_frame_error_history_is_bounded_but_counted(fake_board):
    def handler(request):
        errors = [rig_pb2.BoardMessage(frame_error=rig_pb2.FrameError(
            error=rig_pb2.ERR_CRC, bad_frames=i + 1)) for i in range(FRAME_ERRORS_KEPT + 44)]
        return errors + [answer(request)]

    client = RigClient(fake_board(handler).path, timeout=5.0)
    client.heartbeat()
    assert client.frame_error_count == FRAME_ERRORS_KEPT + 44
    assert len(client.frame_errors) == FRAME_ERRORS_KEPT
    assert client.frame_errors[-1].bad_frames == FRAME_ERRORS_KEPT + 44
    client.close()


def test_corrupt_board_frame_raises_link_error(fake_board):
    def handler(request):
        wire = bytearray(encode_frame(answer(request).SerializeToString()))
        wire[1] ^= 0x01
        return [bytes(wire)]

    client = RigClient(fake_board(handler).path, timeout=0.5)
    with pytest.raises(RigLinkError, match="CRC mismatch"):
        client.heartbeat()
    client.close()


def test_context_manager_vents_on_exit_even_after_an_error(fake_board):
    board = fake_board()
    with RigClient(board.path) as client:
        client.heartbeat()
    assert [r.WhichOneof("body") for r in board.requests] == ["heartbeat", "vent"]

    with pytest.raises(KeyError):
        with RigClient(board.path):
            raise KeyError("user code failed")
    assert board.requests[-1].WhichOneof("body") == "vent"


def test_context_manager_reports_when_venting_fails(fake_board):
    with pytest.raises(RigLinkError, match="could not vent the board on close"):
        with RigClient(fake_board(lambda r: []).path, timeout=0.2):
            pass


def test_refuses_1200_baud_before_opening_anything():
    with pytest.raises(ValueError, match="1200 baud"):
        RigClient("/dev/ttyACM-does-not-exist", baudrate=1200)


def test_missing_port_is_a_clear_link_error():
    with pytest.raises(RigLinkError, match="cannot open rig port /dev/ttyACM-does-not-exist"):
        RigClient("/dev/ttyACM-does-not-exist")


def test_waypoints_are_sent_in_chunks_with_append(fake_board):
    board = fake_board()
    client = RigClient(board.path)
    points = [(float(i), 0.0, 100.0) for i in range(40)]
    client.load_trajectory("waypoints", waypoints=points, dwell_ms=250, loops=2, standalone=True)
    loads = [r.load_trajectory for r in board.requests]
    assert [len(m.waypoints) for m in loads] == [16, 16, 8]
    assert [m.append for m in loads] == [False, True, True]
    assert all(m.dwell_ms == 250 and m.loops == 2 and m.standalone for m in loads)
    assert [p.x for m in loads for p in m.waypoints] == [float(i) for i in range(40)]
    client.close()


def test_shape_trajectory_parameters_reach_the_board(fake_board):
    board = fake_board()
    client = RigClient(board.path)
    client.load_trajectory("circle", centre=(1, 2, 150), radius=20, rotation_x_deg=30,
                           spacing=4, dwell_ms=100, start_at_boot=True)
    (message,) = [r.load_trajectory for r in board.requests]
    assert message.shape == rig_pb2.TRAJECTORY_CIRCLE
    assert (message.centre.x, message.centre.y, message.centre.z) == (1, 2, 150)
    assert message.radius == 20 and message.rotation_x_deg == 30 and message.start_at_boot
    client.close()


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda c: c.set_digits([10, 256, 3]), r"digits\[1\] \(digit\) must be an integer 0-255"),
        (lambda c: c.set_digits(["7"]), r"digits\[0\]"),
        (lambda c: c.set_digits([-1]), r"digits\[0\]"),
        (lambda c: c.set_limits(link_timeout_ms=-5), "link_timeout_ms must be an integer"),
        (lambda c: c.set_target("a", 0, 0), "three finite numbers"),
        (lambda c: c.load_trajectory("circle", radius=math.inf), "radius must be a finite"),
        (lambda c: c.load_trajectory("line", dwell_ms=-1), "dwell_ms must be an integer"),
        (lambda c: c.set_digits([1] * 9), "at most 8 channels"),
        (lambda c: c.set_digits([1.5]), r"digits\[0\]"),
        (lambda c: c.set_target(math.nan, 0, 0), "three finite numbers"),
        (lambda c: c.set_limits(max_digit=[300]), r"max_digit\[0\]"),
        (lambda c: c.load_trajectory("spiral"), "shape must be one of"),
        (lambda c: c.load_trajectory("waypoints"), "at least one waypoint"),
    ],
)
def test_bad_arguments_are_refused_before_sending(fake_board, call, message):
    board = fake_board()
    client = RigClient(board.path)
    with pytest.raises(ValueError, match=message):
        call(client)
    assert board.requests == []
    client.close()
