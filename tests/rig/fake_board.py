"""A scripted fake board on a pseudo-terminal, for client tests that need answers the virtual
Due cannot give (new bodies, late or wrong answers, silence). Import the fixture into a test
module with `from fake_board import fake_board  # noqa: F401`."""

import os
import select
import threading
import tty

import pytest

from host.rig import rig_pb2
from host.rig.framing import FrameDecoder, FramingError, encode_frame


class FakeBoard:
    """Answers each decoded Request with handler(request) -> list of BoardMessage or bytes.

    Keeps every raw byte received (raw), every decoded Request (requests) and every frame it
    could not decode (bad_frames).
    """

    def __init__(self, handler):
        self.handler = handler
        self.requests = []
        self.bad_frames = []
        self.raw = bytearray()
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
            data = os.read(self._master, 4096)
            self.raw += data
            for payload in decoder.feed(data):
                if isinstance(payload, FramingError):
                    self.bad_frames.append(payload)
                    continue
                request = rig_pb2.Request.FromString(payload)
                self.requests.append(request)
                for item in self.handler(request):
                    self.send(item)

    def send(self, item):
        """Write a BoardMessage (framed) or raw bytes to the host."""
        data = item if isinstance(item, bytes) else encode_frame(item.SerializeToString())
        os.write(self._master, data)

    def bodies(self):
        return [r.WhichOneof("body") for r in self.requests]

    def close(self):
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join()
        os.close(self._master)
        os.close(self._slave)


def answer(request, **body):
    return rig_pb2.BoardMessage(response=rig_pb2.Response(seq=request.seq, **body))


# The body of the board's OK answer per request, as proto/README.md's table gives it.
PROTOCOL_ANSWER = {
    "get_info": "info", "get_status": "status", "heartbeat": None, "set_digits": "digits",
    "set_target": "target", "vent": "digits", "estop": "status", "clear_fault": "status",
    "set_limits": "info", "load_trajectory": "status", "play": "status", "pause": "status",
    "stop": "status", "clear_boot_trajectory": "status", "model_begin": "upload",
    "model_chunk": "upload", "model_commit": "info", "model_revert": "info",
    "load_digit_points": "status", "store_trajectory": "info", "play_stored": "status",
}


def typed_answer(request):
    """The OK answer to request, with an empty body of the type the protocol gives it."""
    body = PROTOCOL_ANSWER[request.WhichOneof("body")]
    response = rig_pb2.Response(seq=request.seq)
    if body is not None:
        getattr(response, body).SetInParent()
    return rig_pb2.BoardMessage(response=response)


def ok(request):
    return [typed_answer(request)]


@pytest.fixture
def fake_board():
    """fake_board(handler=ok) -> FakeBoard, closed after the test."""
    boards = []

    def make(handler=ok):
        board = FakeBoard(handler)
        boards.append(board)
        return board

    yield make
    for board in boards:
        board.close()
