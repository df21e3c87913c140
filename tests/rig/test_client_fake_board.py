"""RigClient against a scripted fake board on a pseudo-terminal (no firmware needed): matching,
sequence numbers, stale answers, retries, typed bodies, errors."""

import math
import time

import pytest

from fake_board import answer, fake_board, typed_answer  # noqa: F401 (fake_board: fixture)
from host.rig import rig_pb2
from host.rig.client import ANSWER_BODY, FRAME_ERRORS_KEPT, IDEMPOTENT, SEQ_MAX, RigClient
from host.rig.errors import (
    ERROR_MEANINGS,
    MODEL_CHECK_MEANINGS,
    RigError,
    RigFrameError,
    RigLinkError,
    RigTimeoutError,
    describe_error,
    describe_model_check,
)
from host.rig.framing import encode_frame


def status_answer(request, **fields):
    return answer(request, status=rig_pb2.Status(**fields))


def test_info_round_trip_and_consecutive_sequence_numbers(fake_board):
    board = fake_board(lambda r: [answer(r, info=rig_pb2.Info(board_id="fake", channel_count=3))])
    client = RigClient(board.path, timeout=1.0)
    assert client.info().board_id == "fake"
    assert client.info().channel_count == 3
    first, second = (r.seq for r in board.requests)
    assert first != 0 and second == first % SEQ_MAX + 1
    assert board.bodies() == ["get_info", "get_info"]
    client.close()


def test_every_connection_starts_at_a_random_seq(fake_board):
    board = fake_board()
    for _ in range(8):
        client = RigClient(board.path)
        client.heartbeat()
        client.close()
    starts = [r.seq for r in board.requests]
    assert 0 not in starts
    assert len(set(starts)) == len(starts)  # 8 draws of 2**32-1 values: equal by chance ~1e-8


def test_sequence_number_skips_zero_on_wrap(fake_board):
    board = fake_board()
    client = RigClient(board.path)
    client._seq = SEQ_MAX - 1
    client.heartbeat()
    client.heartbeat()
    client.heartbeat()
    assert [r.seq for r in board.requests] == [SEQ_MAX, 1, 2]
    client.close()


def test_the_first_byte_after_opening_is_the_flush(fake_board):
    board = fake_board()
    client = RigClient(board.path)
    client.heartbeat()
    assert board.raw[0] == 0x00 and board.raw[1] != 0x00  # the flush, then the first frame
    client.close()


def test_a_half_written_frame_from_before_does_not_fail_the_first_request(fake_board):
    board = fake_board()
    earlier = RigClient(board.path)
    request = rig_pb2.Request(seq=7, get_status=rig_pb2.GetStatus())
    earlier.send_raw(encode_frame(request.SerializeToString())[:-3])  # cut before its end
    earlier.close()
    client = RigClient(board.path, timeout=0.5, retries=0)
    client.status()
    assert len(board.bad_frames) == 1 and board.bodies() == ["get_status"]
    client.close()


def test_telemetry_is_queued_and_answers_to_other_seqs_discarded(fake_board):
    def handler(request):
        telemetry = [
            rig_pb2.BoardMessage(telemetry=rig_pb2.Telemetry(
                uptime_ms=100 + i, point_reached=rig_pb2.PointReached(index=i)))
            for i in range(2)
        ]
        stale = status_answer(rig_pb2.Request(seq=request.seq + 1000), uptime_ms=1)
        return telemetry + [stale, status_answer(request, uptime_ms=555, digits=[1, 2, 3])]

    client = RigClient(fake_board(handler).path)
    status = client.status()
    assert status.uptime_ms == 555 and list(status.digits) == [1, 2, 3]
    assert client.discarded_responses == 1
    assert [t.point_reached.index for t in client.drain_telemetry()] == [0, 1]
    assert client.drain_telemetry() == []
    client.close()


def test_an_earlier_writers_late_answer_is_never_taken_as_the_reply(fake_board):
    """Client A asks and gives up; its answer comes late, just before the answer to client B on
    the same port. With every client counting from 1 B took A's answer nearly every time."""
    late = {}

    def handler(request):
        if "seq" not in late:  # A's request: the board is slow, the answer comes later
            late["seq"] = request.seq
            return []
        earlier = status_answer(rig_pb2.Request(seq=late.pop("seq")), uptime_ms=111)
        return [earlier, status_answer(request, uptime_ms=222)]

    board = fake_board(handler)
    rounds = 20
    for _ in range(rounds):
        writer = RigClient(board.path, timeout=0.02, retries=0)
        with pytest.raises(RigTimeoutError):
            writer.status()
        writer.close()
        client = RigClient(board.path, timeout=1.0)
        assert client.status().uptime_ms == 222
        assert client.discarded_responses == 1
        client.close()
    assert len(board.requests) == 2 * rounds


def test_an_answer_under_our_seq_with_another_body_is_discarded(fake_board):
    def handler(request):
        wrong = answer(request, info=rig_pb2.Info(board_id="not a status"))
        return [wrong, status_answer(request, uptime_ms=42)]

    client = RigClient(fake_board(handler).path)
    assert client.status().uptime_ms == 42
    assert client.discarded_responses == 1
    client.close()


def test_a_wrong_body_alone_times_out_naming_what_was_discarded(fake_board):
    client = RigClient(fake_board(lambda r: [answer(r, info=rig_pb2.Info())]).path,
                       timeout=0.2)
    with pytest.raises(RigTimeoutError,
                       match=r"no answer to set_digits \(seq \d+\).*carrying info instead of digits"):
        client.set_digits([1, 2, 3])
    client.close()


def test_every_call_returns_its_typed_body(fake_board):
    board = fake_board(lambda r: [typed_answer(r)])
    client = RigClient(board.path)
    calls = {
        "get_info": (client.info, rig_pb2.Info),
        "get_status": (client.status, rig_pb2.Status),
        "set_digits": (lambda: client.set_digits([1, 2, 3]), rig_pb2.DigitsApplied),
        "set_target": (lambda: client.set_target(1, 2, 3), rig_pb2.TargetSolved),
        "vent": (client.vent, rig_pb2.DigitsApplied),
        "estop": (client.estop, rig_pb2.Status),
        "clear_fault": (client.clear_fault, rig_pb2.Status),
        "set_limits": (lambda: client.set_limits([117] * 3), rig_pb2.Info),
        "load_trajectory": (lambda: client.load_trajectory("circle", centre=(0, 0, -170),
                                                           radius=10), rig_pb2.Status),
        "play": (client.play, rig_pb2.Status),
        "pause": (client.pause, rig_pb2.Status),
        "stop": (client.stop, rig_pb2.Status),
        "clear_boot_trajectory": (client.clear_boot_trajectory, rig_pb2.Status),
        "model_revert": (client.revert_model, rig_pb2.Info),
        "load_digit_points": (lambda: client.load_digit_trajectory([(1, 2, 3)], [(4, 5, 6)]),
                              rig_pb2.Status),
        "store_trajectory": (lambda: client.store_trajectory(boot=True), rig_pb2.Info),
        "play_stored": (client.play_stored, rig_pb2.Status),
    }
    upload = ["model_begin", "model_chunk", "model_chunk", "model_commit"]  # 300 bytes: 2 chunks
    assert set(calls) | {"heartbeat"} | set(upload) == set(ANSWER_BODY)
    for body, (call, kind) in calls.items():
        assert isinstance(call(), kind), body
    assert client.heartbeat() is None
    assert isinstance(client.upload_model(bytes(300), bytes(16)), rig_pb2.Info)
    assert board.bodies() == list(calls) + ["heartbeat"] + upload
    client.close()


def test_idempotent_requests_are_retried_under_a_new_seq(fake_board):
    seen = []

    def handler(request):  # the first try of every request gets lost
        seen.append(request.WhichOneof("body"))
        return [] if seen.count(seen[-1]) == 1 else [typed_answer(request)]

    board = fake_board(handler)
    client = RigClient(board.path, timeout=0.25, retries=2)
    client.status()
    client.info()
    client.heartbeat()
    client.vent()
    client.estop()
    assert board.bodies() == [b for b in ["get_status", "get_info", "heartbeat", "vent", "estop"]
                              for _ in range(2)]
    seqs = [r.seq for r in board.requests]
    assert len(set(seqs)) == len(seqs)
    assert client.retried_requests == 5
    assert IDEMPOTENT == {"get_info", "get_status", "heartbeat", "vent", "estop"}
    client.close()


@pytest.mark.parametrize("call, body", [
    (lambda c: c.set_digits([1, 2, 3]), "set_digits"),
    (lambda c: c.set_target(1, 2, 3), "set_target"),
    (lambda c: c.play(), "play"),
    (lambda c: c.load_trajectory("line", start=(0, 0, 0), direction=(1, 0, 0)), "load_trajectory"),
    (lambda c: c.clear_fault(), "clear_fault"),
])
def test_requests_that_act_are_never_retried(fake_board, call, body):
    board = fake_board(lambda r: [])
    client = RigClient(board.path, timeout=0.1, retries=5)
    with pytest.raises(RigTimeoutError, match=f"no answer to {body}"):
        call(client)
    time.sleep(0.05)
    assert board.bodies() == [body]
    client.close()


def test_retries_are_bounded(fake_board):
    board = fake_board(lambda r: [])
    client = RigClient(board.path, timeout=0.05, retries=3)
    with pytest.raises(RigTimeoutError, match=r"no answer to get_status .*try 4 of 4"):
        client.status()
    time.sleep(0.05)
    assert board.bodies() == ["get_status"] * 4
    client.close()


def test_a_late_answer_to_an_earlier_try_is_taken(fake_board):
    tries = []

    def handler(request):
        if request.WhichOneof("body") != "get_status":
            return [typed_answer(request)]
        tries.append(request.seq)
        if len(tries) == 1:  # the first try is answered only once the second one arrived
            return []
        return [status_answer(rig_pb2.Request(seq=tries[0]), uptime_ms=1),
                status_answer(request, uptime_ms=2)]

    client = RigClient(fake_board(handler).path, timeout=0.3, retries=1)
    assert client.status().uptime_ms == 1
    client.heartbeat()  # the answer to the second try has arrived by now: nobody waits for it
    assert client.discarded_responses == 1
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


def test_busy_says_stop_or_vent_first(fake_board):
    client = RigClient(fake_board(lambda r: [answer(r, error=rig_pb2.ERR_BUSY)]).path)
    with pytest.raises(RigError) as caught:
        client.set_digits([1, 1, 1])
    assert str(caught.value) == ("board refused set_digits: ERR_BUSY (refused while a trajectory "
                                 "is playing or paused (stop or vent first))")
    client.close()


def test_a_refused_model_names_the_failed_check(fake_board):
    def handler(request):
        return [answer(request, error=rig_pb2.ERR_MODEL_REJECTED,
                       model_check=rig_pb2.MODEL_CHECK_LIMITS)]

    client = RigClient(fake_board(handler).path)
    with pytest.raises(RigError) as caught:
        client.clear_boot_trajectory()  # any request: the client reports what the board says
    assert caught.value.model_check == rig_pb2.MODEL_CHECK_LIMITS
    assert str(caught.value) == (
        "board refused clear_boot_trajectory: ERR_MODEL_REJECTED (the uploaded model failed one "
        "of the board's checks): MODEL_CHECK_LIMITS (the model was trained on digits above the "
        "board's limits (raise them with set_limits, or train within them))")
    client.close()


def test_every_error_code_and_model_check_has_a_meaning():
    for code in rig_pb2.ErrorCode.values():
        assert ERROR_MEANINGS.get(code), rig_pb2.ErrorCode.Name(code)
    for check in rig_pb2.ModelCheck.values():
        assert MODEL_CHECK_MEANINGS.get(check), rig_pb2.ModelCheck.Name(check)
    assert set(MODEL_CHECK_MEANINGS) == set(rig_pb2.ModelCheck.values())
    assert "unknown" in describe_error(999)
    assert "unknown" in describe_model_check(999)
    assert describe_model_check(rig_pb2.MODEL_CHECK_CRC).startswith("MODEL_CHECK_CRC (")


def test_silent_board_times_out(fake_board):
    client = RigClient(fake_board(lambda r: []).path, timeout=0.2, retries=0)
    with pytest.raises(RigTimeoutError, match=r"no answer to heartbeat \(seq \d+\)"):
        client.heartbeat()
    client.close()


def test_frame_error_without_answer_is_reported(fake_board):
    frame_error = rig_pb2.BoardMessage(
        frame_error=rig_pb2.FrameError(error=rig_pb2.ERR_CRC, bad_frames=4))
    client = RigClient(fake_board(lambda r: [frame_error]).path, timeout=0.2, retries=0)
    with pytest.raises(RigFrameError, match="ERR_CRC.*4 bad frame"):
        client.status()
    assert len(client.frame_errors) == 1
    client.close()


def test_frame_error_naming_our_seq_is_raised_at_once_and_not_retried(fake_board):
    def handler(request):
        return [rig_pb2.BoardMessage(frame_error=rig_pb2.FrameError(
            error=rig_pb2.ERR_DECODE, bad_frames=1, seq=request.seq))]

    board = fake_board(handler)
    client = RigClient(board.path, timeout=30.0)
    with pytest.raises(RigFrameError, match="rejected the set_digits request: ERR_DECODE"):
        client.set_digits([1, 2, 3])  # raised long before the 30 s timeout
    with pytest.raises(RigFrameError, match="rejected the get_status request: ERR_DECODE"):
        client.status()
    assert board.bodies() == ["set_digits", "get_status"]
    client.close()


def test_frame_error_before_a_good_answer_does_not_lose_the_answer(fake_board):
    frame_error = rig_pb2.BoardMessage(frame_error=rig_pb2.FrameError(error=rig_pb2.ERR_DECODE))
    client = RigClient(fake_board(lambda r: [frame_error, typed_answer(r)]).path)
    assert client.heartbeat() is None
    assert client.frame_errors[0].error == rig_pb2.ERR_DECODE
    assert client.wait_frame_error(0.1).error == rig_pb2.ERR_DECODE
    with pytest.raises(RigTimeoutError, match="no frame error"):
        client.wait_frame_error(0.05)  # each frame error is handed out once
    client.close()


def test_frame_error_history_is_bounded_but_counted(fake_board):
    def handler(request):
        errors = [rig_pb2.BoardMessage(frame_error=rig_pb2.FrameError(
            error=rig_pb2.ERR_CRC, bad_frames=i + 1)) for i in range(FRAME_ERRORS_KEPT + 44)]
        return errors + [typed_answer(request)]

    client = RigClient(fake_board(handler).path, timeout=5.0)
    client.heartbeat()
    assert client.frame_error_count == FRAME_ERRORS_KEPT + 44
    assert len(client.frame_errors) == FRAME_ERRORS_KEPT
    assert client.frame_errors[-1].bad_frames == FRAME_ERRORS_KEPT + 44
    assert client.wait_frame_error(0.1).bad_frames == 45  # the oldest one still kept
    client.close()


def test_corrupt_board_frame_is_named_when_no_answer_comes(fake_board):
    def handler(request):
        wire = bytearray(encode_frame(typed_answer(request).SerializeToString()))
        wire[1] ^= 0x01
        return [bytes(wire)]

    client = RigClient(fake_board(handler).path, timeout=0.3, retries=0)
    with pytest.raises(RigLinkError, match="1 corrupt board frame.*CRC mismatch"):
        client.heartbeat()
    assert client.corrupt_frames == 1
    client.close()


def test_a_corrupt_frame_is_survived_when_the_answer_follows(fake_board):
    def handler(request):
        return [b"\x05\x41\x42\x00", typed_answer(request)]

    client = RigClient(fake_board(handler).path)
    client.heartbeat()
    assert client.corrupt_frames == 1 and "corrupt frame" in client.link_problems[-1]
    client.close()


def test_context_manager_vents_on_exit_even_after_an_error(fake_board):
    board = fake_board()
    with RigClient(board.path) as client:
        client.heartbeat()
    assert board.bodies() == ["heartbeat", "vent"]

    with pytest.raises(KeyError):
        with RigClient(board.path):
            raise KeyError("user code failed")
    assert board.bodies()[-1] == "vent"


def test_context_manager_reports_when_venting_fails(fake_board):
    with pytest.raises(RigLinkError, match="could not vent the board on close"):
        with RigClient(fake_board(lambda r: []).path, timeout=0.1, retries=0):
            pass


def test_refuses_1200_baud_before_opening_anything():
    with pytest.raises(ValueError, match="1200 baud"):
        RigClient("/dev/ttyACM-does-not-exist", baudrate=1200)


def test_missing_port_is_a_clear_link_error():
    with pytest.raises(RigLinkError, match="cannot open rig port /dev/ttyACM-does-not-exist"):
        RigClient("/dev/ttyACM-does-not-exist")


def test_a_vanished_board_fails_every_call_at_once(fake_board):
    board = fake_board()
    client = RigClient(board.path, timeout=30.0)
    client.heartbeat()
    board.close()
    start = time.monotonic()
    with pytest.raises(RigLinkError, match="cannot (read from|write to) rig port"):
        client.status()
    assert time.monotonic() - start < 5.0  # not after 3 x 30 s
    client.close()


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
        (lambda c: c.request("spin", rig_pb2.ModelBegin()), "not a request this client knows"),
    ],
)
def test_bad_arguments_are_refused_before_sending(fake_board, call, message):
    board = fake_board()
    client = RigClient(board.path)
    with pytest.raises(ValueError, match=message):
        call(client)
    assert board.requests == []
    client.close()


@pytest.mark.parametrize("kwargs, message", [
    (dict(timeout=0), "timeout must be positive"),
    (dict(retries=-1), "retries must be an integer"),
    (dict(time_scale=0), "time_scale must be a positive number"),
])
def test_bad_client_options_are_refused(fake_board, kwargs, message):
    with pytest.raises(ValueError, match=message):
        RigClient(fake_board().path, **kwargs)
