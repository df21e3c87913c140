"""The Python client against the virtual Due over its pseudo-terminal, DAC tap recording.

The virtual Due runs the same rig::Board core as the Due, so these are the protocol's
end-to-end tests: requests, limits, bad frames, link loss, faults, trajectory playback.
"""

import math
import time
from pathlib import Path

import numpy as np
import pytest
from google.protobuf.message import DecodeError

from host.rig import rig_pb2
from host.rig.errors import RigError, RigFrameError
from host.rig.framing import encode_frame
from host.trajectory import TRAJECTORIES

VECTORS = Path(__file__).parent / "vectors"
DEFAULT_MAX_DIGIT = 82
# Targets (mm) inside the default model's workspace (the simulated module's tips for digits
# (40,10,10), (10,40,10), (10,10,40), (30,30,30)); how well the model inverts them is the model
# tests' business, here they only need distinct answers.
WORKSPACE_POINTS = [(60.8, 0.0, -159.6), (-30.4, -52.6, -159.6), (-30.4, 52.6, -159.6),
                    (0.0, 0.0, -186.8)]
BOARD_ERROR_OF = {  # framing error kind in bad_frames.hex -> what the board may answer
    "crc": {rig_pb2.ERR_CRC},
    "cobs": {rig_pb2.ERR_DECODE, rig_pb2.ERR_CRC},
    "short": {rig_pb2.ERR_DECODE, rig_pb2.ERR_CRC},
    "oversize": {rig_pb2.ERR_OVERSIZE},
}


def read_vectors(name):
    rows = []
    for line in (VECTORS / name).read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            a, b = line.split(" ")
            rows.append((b"" if a == "-" else bytes.fromhex(a), b))
    return rows


def channels(latch, count=3):
    return latch.codes[:count]


def latch_of(rig, digits, after=0, timeout=2.0):
    return rig.tap.wait_for(lambda l: channels(l, len(digits)) == tuple(digits), timeout, after)


def collect_telemetry(client, until, timeout):
    """Telemetry in arrival order up to and including the first item for which until() holds."""
    items = []
    deadline = time.monotonic() + timeout
    while True:
        item = client.next_telemetry(max(0.0, deadline - time.monotonic()))
        items.append(item)
        if until(item):
            return items


# ---------------------------------------------------------------- identity and digits


def test_info_describes_the_virtual_due(rig):
    info = rig.client.info()
    assert info.protocol_version == 2
    assert info.board_id == "virtual-due"
    assert info.firmware_version
    assert info.channel_count == 3
    assert list(info.max_digit) == [DEFAULT_MAX_DIGIT] * 3
    assert info.link_timeout_ms == 2000
    assert not info.watchdog_reset


def test_boot_zeroes_the_outputs(rig):
    first = rig.tap.wait_for(lambda l: True, timeout=2.0)
    assert first.codes == (0,) * 8


def test_set_digits_changes_all_channels_in_one_latch(rig):
    rig.tap.wait_for(lambda l: True, timeout=2.0)  # the boot latch is in before we count
    rig.client.heartbeat()
    before = len(rig.tap.latches())
    applied = rig.client.set_digits([10, 20, 30])
    assert list(applied.digits) == [10, 20, 30] and not applied.clamped
    latch = latch_of(rig, (10, 20, 30), after=before)
    new = rig.tap.latches()[before:]
    # the first latch after the request already holds all three values: no channel moved alone
    assert new[0] == latch
    assert latch.codes[3:] == (0,) * 5
    assert list(rig.client.status().digits) == [10, 20, 30]


def test_digits_over_the_limit_are_clamped_and_reported(rig):
    applied = rig.client.set_digits([100, 50, 255])
    assert list(applied.digits) == [82, 50, 82] and applied.clamped
    latch_of(rig, (82, 50, 82))
    # a McKibben module allows 117
    rig.client.set_limits(max_digit=[117, 117, 117])
    assert list(rig.client.info().max_digit) == [117, 117, 117]
    applied = rig.client.set_digits([100, 50, 255])
    assert list(applied.digits) == [100, 50, 117] and applied.clamped
    latch_of(rig, (100, 50, 117))


def test_invalid_requests_are_refused_and_change_no_output(rig):
    rig.client.set_digits([5, 6, 7])
    latch_of(rig, (5, 6, 7))
    before = len(rig.tap.latches())
    with pytest.raises(RigError, match="ERR_INVALID"):
        rig.client.request("set_target", rig_pb2.SetTarget(x=math.nan, y=0.0, z=-200.0))
    with pytest.raises((RigError, RigFrameError)):
        rig.client.request("set_digits", rig_pb2.SetDigits(digits=[1] * 9))
    assert list(rig.client.status().digits) == [5, 6, 7]
    assert rig.tap.latches()[before:] == []


# ---------------------------------------------------------------- bad frames


def test_bad_frames_get_errors_and_change_no_output(rig):
    client = rig.client
    client.set_digits([11, 22, 33])
    latch_of(rig, (11, 22, 33))
    before = len(rig.tap.latches())
    bad_before = client.status().bad_frames
    bad = read_vectors("bad_frames.hex")
    undecodable = encode_frame(b"\xff\xff\xff\xff")  # valid frame, not a Request
    for wire, kind in bad + [(undecodable, "undecodable")]:
        client.send_raw(wire)
        error = client.wait_frame_error(timeout=1.0)
        expected = BOARD_ERROR_OF.get(kind, {rig_pb2.ERR_DECODE})
        assert error.error in expected, f"{kind} frame {wire[:12].hex()}: got {error.error}"
        client.heartbeat()  # a good frame in between: stay below the bad-frame fault
    status = client.status()
    assert status.bad_frames == bad_before + len(bad) + 1
    assert list(status.digits) == [11, 22, 33]
    assert status.fault == rig_pb2.FAULT_NONE
    assert rig.tap.latches()[before:] == []


def test_garbage_between_frames_does_not_hide_the_next_request(rig):
    client = rig.client
    client.send_raw(b"noise without delimiter \x00")
    client.wait_frame_error(timeout=1.0)
    assert list(client.set_digits([3, 4, 5]).digits) == [3, 4, 5]


def test_repeated_bad_frames_latch_a_fault_until_cleared(rig):
    client = rig.client
    client.set_digits([20, 20, 20])
    latch_of(rig, (20, 20, 20))
    for _ in range(8):
        client.send_raw(b"\x05\x41\x42\x00")
        client.wait_frame_error(timeout=1.0)
    status = client.status()
    assert status.fault == rig_pb2.FAULT_BAD_FRAMES
    assert list(status.digits) == [0, 0, 0]
    latch_of(rig, (0, 0, 0))
    with pytest.raises(RigError, match="ERR_FAULT"):
        client.set_digits([20, 20, 20])
    client.clear_fault()
    assert client.status().fault == rig_pb2.FAULT_NONE
    assert list(client.status().digits) == [0, 0, 0]  # clearing does not re-pressurise
    assert list(client.set_digits([20, 20, 20]).digits) == [20, 20, 20]


def test_estop_vents_and_latches_until_cleared(rig):
    client = rig.client
    client.set_digits([30, 30, 30])
    latch_of(rig, (30, 30, 30))
    status = client.estop()
    assert status.fault == rig_pb2.FAULT_ESTOP and list(status.digits) == [0, 0, 0]
    latch_of(rig, (0, 0, 0))
    raised = collect_telemetry(client, lambda t: t.WhichOneof("event") == "fault_raised", timeout=1.0)
    assert raised[-1].fault_raised == rig_pb2.FAULT_ESTOP
    with pytest.raises(RigError, match="ERR_FAULT"):
        client.set_target(0.0, 0.0, -170.0)
    client.clear_fault()
    assert list(client.status().digits) == [0, 0, 0]  # clearing does not re-pressurise
    assert list(client.set_digits([30, 30, 30]).digits) == [30, 30, 30]


# ---------------------------------------------------------------- link loss


def test_silence_vents_after_the_link_timeout(rig):
    client = rig.client
    client.set_limits(link_timeout_ms=300)
    client.set_digits([30, 40, 50])
    pressurised = latch_of(rig, (30, 40, 50))
    vented = latch_of(rig, (0, 0, 0), after=rig.tap.latches().index(pressurised), timeout=3.0)
    # The timeout runs from the request's arrival, which precedes its latch by a poll pass.
    silent_ms = vented.board_ms - pressurised.board_ms
    assert 300 - 10 <= silent_ms <= 300 + 100, silent_ms
    lost = collect_telemetry(client, lambda t: t.WhichOneof("event") == "link_lost", 2.0)
    assert lost[-1].link_lost
    status = client.status()
    assert status.link_lost and list(status.digits) == [0, 0, 0]


def test_default_link_timeout_on_an_accelerated_clock(start_rig):
    rig = start_rig(time_scale=10)
    rig.client.set_digits([15, 15, 15])
    pressurised = latch_of(rig, (15, 15, 15))
    vented = latch_of(rig, (0, 0, 0), after=rig.tap.latches().index(pressurised), timeout=3.0)
    assert 2000 - 50 <= vented.board_ms - pressurised.board_ms <= 2000 + 200


def test_heartbeats_keep_the_link_alive(rig):
    client = rig.client
    client.set_limits(link_timeout_ms=300)
    client.set_digits([25, 25, 25])
    start = len(rig.tap.latches())
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        client.heartbeat()
        time.sleep(0.1)
    assert all(channels(l) != (0, 0, 0) for l in rig.tap.latches()[start:])
    assert list(client.status().digits) == [25, 25, 25]


def test_closing_the_client_vents(rig):
    from host.rig.client import RigClient  # reconnects to read the Status after the close

    with rig.client as client:
        client.set_digits([12, 13, 14])
        pressurised = latch_of(rig, (12, 13, 14))
    rig.client = None
    vented = latch_of(rig, (0, 0, 0), after=rig.tap.latches().index(pressurised))
    # the close's vent, long before the 2000 ms link timeout would have vented the board
    assert vented.board_ms - pressurised.board_ms < 1000
    rig.client = RigClient(rig.due.pty_path, timeout=2.0)
    status = rig.client.status()
    assert list(status.digits) == [0, 0, 0]
    assert not status.link_lost and status.fault == rig_pb2.FAULT_NONE


def test_sigterm_vents_and_exits_cleanly(rig):
    rig.client.set_digits([12, 13, 14])
    pressurised = latch_of(rig, (12, 13, 14))
    assert rig.due.stop() == 0
    latch_of(rig, (0, 0, 0), after=rig.tap.latches().index(pressurised))


def test_watchdog_reset_is_reported_and_latched(start_rig):
    client = start_rig(extra_args=["--watchdog-reset"]).client
    assert client.info().watchdog_reset
    assert client.status().fault == rig_pb2.FAULT_WATCHDOG
    with pytest.raises(RigError, match="ERR_FAULT"):
        client.set_digits([1, 1, 1])
    client.clear_fault()
    assert list(client.set_digits([1, 1, 1]).digits) == [1, 1, 1]


# ---------------------------------------------------------------- set target (default model)


def test_set_target_answers_cluster_digits_and_drives_the_dac(rig):
    client = rig.client
    info = client.info()
    assert info.model_clusters > 0 and len(info.model_id) == 16
    answers = []
    for point in WORKSPACE_POINTS:
        solved = client.set_target(*point)
        assert 0 <= solved.cluster < info.model_clusters
        assert len(solved.digits) == 3
        assert all(d <= DEFAULT_MAX_DIGIT for d in solved.digits)
        latch_of(rig, tuple(solved.digits))
        assert list(client.status().digits) == list(solved.digits)
        answers.append((solved.cluster, tuple(solved.digits)))
    assert len(set(answers)) == len(answers)  # distinct targets, distinct answers
    # the board's inverse is deterministic
    again = client.set_target(*WORKSPACE_POINTS[0])
    assert (again.cluster, tuple(again.digits)) == answers[0]


def test_set_target_reports_clamping(rig):
    client = rig.client
    far = client.set_target(500.0, 500.0, 500.0)
    assert far.clamped and all(d <= DEFAULT_MAX_DIGIT for d in far.digits)
    free = client.set_target(*WORKSPACE_POINTS[0])
    highest = max(free.digits)
    assert highest > 5, free
    limit = highest - 5
    client.set_limits(max_digit=[limit] * 3)
    limited = client.set_target(*WORKSPACE_POINTS[0])
    assert limited.clamped and max(limited.digits) == limit
    latch_of(rig, tuple(limited.digits))


# ---------------------------------------------------------------- trajectories


# Board-clock jitter allowed on one timestamp: about 12 real ms of scheduling delay at time
# scale 5 (what a loaded 2-core CI machine shows).
JITTER_BOARD_MS = 60


def assert_spaced_by(dwell_ms, stamps_ms):
    """Consecutive stamps one dwell apart, and no drift accumulating over the run."""
    spacing = [b - a for a, b in zip(stamps_ms, stamps_ms[1:])]
    assert all(abs(s - dwell_ms) <= JITTER_BOARD_MS for s in spacing), spacing
    drift = [t - stamps_ms[0] - k * dwell_ms for k, t in enumerate(stamps_ms)]
    assert all(abs(d) <= JITTER_BOARD_MS for d in drift), drift


def point_events(items):
    return [t for t in items if t.WhichOneof("event") == "point_reached"]


def test_standalone_playback_reaches_points_in_order_with_the_dwell(start_rig):
    rig = start_rig(time_scale=5)
    client = rig.client
    client.set_limits(link_timeout_ms=200)  # far shorter than the playback: must be ignored
    points = WORKSPACE_POINTS[:3]
    client.load_trajectory("waypoints", waypoints=points, dwell_ms=1000, loops=2,
                           standalone=True)
    client.play()
    items = collect_telemetry(
        client, lambda t: t.WhichOneof("event") == "playback" and t.playback == rig_pb2.PLAYBACK_DONE,
        timeout=10.0)
    assert not [t for t in items if t.WhichOneof("event") == "link_lost"]
    reached = point_events(items)
    assert [(t.point_reached.index, t.point_reached.loop) for t in reached] == [
        (0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (2, 1)]
    for event, point in zip(reached, points * 2):
        target = event.point_reached.target
        assert (target.x, target.y, target.z) == pytest.approx(point, abs=1e-3)
    assert_spaced_by(1000, [t.uptime_ms for t in reached])
    # each commanded point reached the DAC, in order
    after = 0
    for event in reached:
        latch = latch_of(rig, tuple(event.point_reached.digits), after=after)
        after = rig.tap.latches().index(latch) + 1


def test_hosted_playback_stops_and_vents_when_the_host_goes_silent(start_rig):
    rig = start_rig(time_scale=10)
    client = rig.client
    client.set_limits(link_timeout_ms=200)
    client.load_trajectory("waypoints", waypoints=WORKSPACE_POINTS[:3], dwell_ms=1000)
    client.play()
    items = collect_telemetry(client, lambda t: t.WhichOneof("event") == "link_lost", 5.0)
    assert len(point_events(items)) == 1  # lost long before the first dwell ended
    status = client.status()
    assert status.playback != rig_pb2.PLAYBACK_PLAYING and list(status.digits) == [0, 0, 0]


def test_line_trajectory_point_count_follows_the_spacing(start_rig):
    rig = start_rig(time_scale=50)
    client = rig.client
    # L = 20 mm at 4 mm spacing: n = 5 segments, 6 points including both ends
    # standalone: at 50x the 2 s link timeout is 40 ms of real time, which a loaded machine can
    # miss between two telemetry reads; the point generation, not the link, is under test here
    client.load_trajectory("line", start=(40.0, 0.0, -205.0), direction=(0.0, 20.0, 0.0),
                           spacing=4.0, dwell_ms=100, standalone=True)
    client.play()
    items = collect_telemetry(
        client, lambda t: t.WhichOneof("event") == "playback" and t.playback == rig_pb2.PLAYBACK_DONE,
        timeout=10.0)
    targets = [(t.point_reached.target.x, t.point_reached.target.y, t.point_reached.target.z)
               for t in point_events(items)]
    assert [y for _, y, _ in targets] == pytest.approx([0.0, 4.0, 8.0, 12.0, 16.0, 20.0], abs=1e-3)
    host_points = TRAJECTORIES["line"]((40.0, 0.0, -205.0), (0.0, 20.0, 0.0), spacing=4.0)
    assert np.allclose(host_points, targets, atol=1e-3)


def spec_points(shape, centre, radius, rotation_x_deg, spacing):
    """Closed-curve points exactly as common.md specifies them (thesis eq. 4.4, 4.5)."""
    if shape == "circle":
        n = max(3, round_half_away(2 * math.pi * radius / spacing))
    else:
        n = max(4, round_half_away(5.24411510858424 * radius / spacing))
    phi = math.radians(rotation_x_deg)
    points = []
    for k in range(n):
        theta = 2 * math.pi * k / n
        if shape == "circle":
            u, v = radius * math.cos(theta), radius * math.sin(theta)
        else:
            d = 1 + math.sin(theta) ** 2
            u, v = radius * math.cos(theta) / d, radius * math.sin(theta) * math.cos(theta) / d
        points.append((centre[0] + u, centre[1] + v * math.cos(phi), centre[2] + v * math.sin(phi)))
    return points


def round_half_away(x):
    return int(math.floor(abs(x) + 0.5)) * (1 if x >= 0 else -1)


@pytest.mark.parametrize("shape, radius, expected_count",
                         [("circle", 10.0, 16), ("lemniscate", 10.0, 13)])
def test_closed_curves_follow_the_thesis_equations(start_rig, shape, radius, expected_count):
    rig = start_rig(time_scale=50)
    client = rig.client
    centre = (0.0, 0.0, -170.0)
    client.load_trajectory(shape, centre=centre, radius=radius, rotation_x_deg=30.0,
                           spacing=4.0, dwell_ms=100, standalone=True)  # see the line test
    client.play()
    items = collect_telemetry(
        client, lambda t: t.WhichOneof("event") == "playback" and t.playback == rig_pb2.PLAYBACK_DONE,
        timeout=10.0)
    reached = point_events(items)
    expected = spec_points(shape, centre, radius, 30.0, 4.0)
    assert len(expected) == expected_count
    assert [t.point_reached.index for t in reached] == list(range(expected_count))
    board_points = [(t.point_reached.target.x, t.point_reached.target.y,
                     t.point_reached.target.z) for t in reached]
    for board_point, point in zip(board_points, expected):
        assert board_point == pytest.approx(point, abs=1e-3)
    # the host's generator (host/trajectory.py) gives the board's points
    host_points = TRAJECTORIES[shape](centre, radius, rotation_x_deg=30.0, spacing=4.0)
    assert np.allclose(host_points, board_points, atol=1e-3)


def test_play_without_trajectory_is_refused(rig):
    with pytest.raises(RigError, match="ERR_NO_TRAJECTORY"):
        rig.client.play()


def test_stored_trajectory_starts_at_boot_without_a_host(start_rig, tmp_path):
    store = tmp_path / "store.bin"
    first = start_rig(time_scale=5, store=store)
    expected = [tuple(first.client.set_target(*p).digits) for p in WORKSPACE_POINTS[:3]]
    first.client.load_trajectory("waypoints", waypoints=WORKSPACE_POINTS[:3], dwell_ms=1000,
                                 standalone=True, start_at_boot=True)
    first.client.vent()
    first.client.close()
    first.client = None
    first.due.stop()
    assert store.exists() and store.stat().st_size > 0

    second = start_rig(time_scale=5, store=store, connect=False)  # nobody opens the pty
    after, latches = 0, []
    for digits in expected:
        latch = latch_of(second, digits, after=after, timeout=5.0)
        latches.append(latch)
        after = second.tap.latches().index(latch) + 1
    assert_spaced_by(1000, [l.board_ms for l in latches])


# ---------------------------------------------------------------- cross-implementation


def test_python_encoded_vectors_are_decoded_by_the_firmware(rig):
    """Each Request in frames.hex, sent byte for byte, is answered under its own seq."""
    client = rig.client
    answered = []
    for payload, wire_hex in read_vectors("frames.hex"):
        try:
            request = rig_pb2.Request.FromString(payload)
        except DecodeError:  # the vectors also hold non-Request payloads
            continue
        if request.seq == 0 or request.WhichOneof("body") is None:
            continue
        try:
            response = client.exchange(bytes.fromhex(wire_hex), request.seq, request.WhichOneof("body"))
        except RigError as error:  # an error answer still proves the frame was decoded
            answered.append((request.seq, error.code_name))
            continue
        answered.append((request.seq, response.WhichOneof("body")))
    bodies = dict(answered)
    assert set(bodies) == {1, 2, 3, 4}
    assert bodies[1] == "info" and bodies[2] == "digits" and bodies[3] == "digits"
    assert bodies[4] in ("target", "ERR_NO_MODEL")


def test_firmware_encoded_messages_decode_and_re_encode_identically(rig):
    client = rig.client
    client.info()
    client.set_digits([0, 7, 0])
    client.status()
    client.set_target(*WORKSPACE_POINTS[1])
    payloads = list(client.received_payloads)
    assert len(payloads) >= 4
    for payload in payloads:
        message = rig_pb2.BoardMessage.FromString(payload)
        assert message.SerializeToString(deterministic=True) == payload, message
