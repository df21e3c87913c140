"""The stored trajectory on the virtual Due, over its pseudo-terminal (proto/README.md, "The
stored trajectory" and its edge cases): a learned digit trajectory loaded in chunks, stored with
what the learning recorded, kept across restarts of the virtual Due (its --store file), played
at power-up with no host after its vented rest, played on request from point 0, clamped to the
limits of now; the capacity; a power cut that tore the newest record; the refusal to replace a
learned trajectory; an e-stop during a stored playback. The DAC tap shows what the valves got.
tests/firmware/test_board_stored_trajectory.cpp proves the same core on a simulated clock.
"""

import pytest

from host.rig import rig_pb2
from host.rig.client import DIGIT_POINTS_PER_CHUNK, RigClient, board_label
from host.rig.errors import RigError

RECORD_PAGES = 21  # rig::kTrajectoryRecordPages
# The tap stamps a latch when LDAC is pulsed, just after the board read the clock its schedule
# counts from: at time scale 1 that reading is at most this many board ms older than the stamp.
STAMP_SLACK_MS = 2
PAGE = 256
LEARNED = {"model_id": "0123456789abcdef0123456789abcdef", "passes": 5, "kept_pass": 4,
           "error_mean_mm": 1.25, "error_max_mm": 2.5}


def commands(n, offset=0):
    """n targets and whole-digit commands, distinct per point (the digits within 82)."""
    targets = [(float(k), -float(k), -185.0) for k in range(n)]
    digits = [((k + offset) % 60, 10 + (k + offset) % 60, 20 + (k + offset) % 60) for k in range(n)]
    return targets, digits


def restart(start_rig, rig, store, **options):
    """Stop the virtual Due (its flash stays in the store file) and start another on it."""
    if rig.client is not None:
        rig.client.close()
        rig.client = None
    rig.due.stop()
    return start_rig(store=store, **options)


def codes(latch):
    return latch.codes[:3]


def played(tap, sequence, timeout=10.0):
    """The latches that first showed each digit vector of `sequence`, in order, then the vent
    after the last; TimeoutError when they do not come."""
    found, after = [], 0
    for digits in [*sequence, (0, 0, 0)]:
        latch = tap.wait_for(lambda latch, d=digits: codes(latch) == d, timeout=timeout, after=after)
        after = tap.latches().index(latch) + 1
        found.append(latch)
    return found


def test_a_learned_trajectory_is_stored_in_chunks_with_what_the_learning_recorded(start_rig, tmp_path):
    store = tmp_path / "flash.bin"
    rig = start_rig(store=store)
    targets, digits = commands(100)
    status = rig.client.load_digit_trajectory(targets, digits, dwell_ms=400, rest_ms=1500)
    assert status.point_count == 100 and status.trajectory_kind == rig_pb2.TRAJECTORY_KIND_DIGITS
    assert 100 > DIGIT_POINTS_PER_CHUNK  # it went in several messages
    info = rig.client.store_trajectory(name="fig-8 learned", learned=LEARNED)
    stored = info.boot_trajectory
    assert stored.stored and not stored.present  # stored, not for power-up
    assert stored.kind == rig_pb2.TRAJECTORY_KIND_DIGITS and stored.point_count == 100
    assert (stored.dwell_ms, stored.rest_ms, stored.loops) == (400, 1500, 1)
    assert stored.name == "fig-8 learned"
    assert stored.learned.model_id.hex() == LEARNED["model_id"]
    assert (stored.learned.passes, stored.learned.kept_pass) == (5, 4)
    assert (stored.learned.error_mean_mm, stored.learned.error_max_mm) == (1.25, 2.5)
    assert info.stored_capacity == 256

    rig = restart(start_rig, rig, store)
    assert rig.client.stored_trajectory().name == "fig-8 learned"  # kept across the restart
    assert rig.client.status().playback == rig_pb2.PLAYBACK_IDLE  # and not played at power-up
    after = len(rig.tap.latches())
    rig.client.start_heartbeat()
    status = rig.client.play_stored()
    assert status.resting and status.from_store and status.standalone and status.point_count == 100
    first = rig.tap.wait_for(lambda latch: codes(latch) != (0, 0, 0), timeout=10, after=after)
    assert codes(first) == digits[0]
    rest_began = rig.tap.latches(after)[0]  # play_stored vents for the rest
    assert codes(rest_began) == (0, 0, 0)
    assert first.board_ms - rest_began.board_ms >= 1500 - STAMP_SLACK_MS


def test_a_boot_trajectory_rests_then_plays_with_no_host_after_every_restart(start_rig, tmp_path):
    store = tmp_path / "flash.bin"
    rig = start_rig(store=store)
    targets, digits = commands(3)
    rig.client.load_digit_trajectory(targets, digits, dwell_ms=300, rest_ms=1000)
    rig.client.store_trajectory(boot=True, name="boot", learned=LEARNED)
    for _ in range(2):
        rig = restart(start_rig, rig, store, connect=False)  # no host at all
        *seen, done = played(rig.tap, digits)
        boot = rig.tap.latches()[0]  # the outputs zeroed at power-up, where the rest begins
        assert codes(boot) == (0, 0, 0)
        # On the board's schedule: point k at rest + k dwells after power-up (a busy host machine
        # may only make one later), then vented after the last dwell.
        for k, latch in enumerate([*seen, done]):
            assert latch.board_ms - boot.board_ms >= 1000 + 300 * k - STAMP_SLACK_MS, k


def test_digits_above_the_limits_of_now_are_clamped_and_flagged(start_rig, tmp_path):
    rig = start_rig(store=tmp_path / "flash.bin")
    client = rig.client
    client.load_digit_trajectory([(1, 2, 3), (4, 5, 6)], [(100, 20, 255), (10, 20, 30)], dwell_ms=500)
    client.store_trajectory()
    client.set_limits([60, 60, 60])
    client.start_heartbeat()
    client.drain_telemetry()
    client.play_stored()
    reached = []
    while len(reached) < 2:
        event = client.next_telemetry(5.0)
        if event.WhichOneof("event") == "point_reached":
            reached.append(event.point_reached)
    assert list(reached[0].digits) == [60, 20, 60] and reached[0].clamped
    assert list(reached[1].digits) == [10, 20, 30] and not reached[1].clamped
    assert reached[0].target.z == 3 and reached[0].cluster == 0
    assert reached[0].predicted_error_mm != reached[0].predicted_error_mm  # NaN: no prediction
    rig.tap.wait_for(lambda latch: codes(latch) == (60, 20, 60), timeout=2)


def test_the_capacity_is_256_points_and_a_chunk_past_it_is_refused_whole(start_rig, tmp_path):
    client = start_rig(store=tmp_path / "flash.bin").client
    targets, digits = commands(256)
    assert client.load_digit_trajectory(targets, digits).point_count == 256
    client.store_trajectory()
    assert client.stored_trajectory().point_count == 256
    more = rig_pb2.LoadDigitPoints(append=True, points=[
        rig_pb2.DigitPoint(target=rig_pb2.Vec3(x=1, y=2, z=3), digits=bytes((1, 2, 3)))])
    with pytest.raises(RigError, match="ERR_INVALID"):
        client.request("load_digit_points", more)
    assert client.status().point_count == 256
    with pytest.raises(RigError, match="ERR_INVALID"):  # one digit per channel, no fewer
        client.request("load_digit_points", rig_pb2.LoadDigitPoints(points=[
            rig_pb2.DigitPoint(target=rig_pb2.Vec3(x=1, y=2, z=3), digits=bytes((1, 2)))]))


def test_a_power_cut_that_tore_the_newest_record_leaves_the_previous_trajectory(start_rig, tmp_path):
    store = tmp_path / "flash.bin"
    rig = start_rig(store=store)
    targets, digits = commands(40)
    rig.client.load_digit_trajectory(targets, digits, dwell_ms=500)
    rig.client.store_trajectory(boot=True, name="previous")  # record 0
    newer_targets, newer_digits = commands(200, offset=7)
    rig.client.load_digit_trajectory(newer_targets, newer_digits, dwell_ms=500)
    rig.client.store_trajectory(boot=True, name="newer", replace=True)  # record 1
    assert rig.client.stored_trajectory().name == "newer"
    rig.client.close()
    rig.client = None
    rig.due.stop()
    # What a power cut while its header page was programmed leaves: the page's second half erased.
    image = bytearray(store.read_bytes())
    header = RECORD_PAGES * PAGE
    image[header + PAGE // 2: header + PAGE] = b"\xff" * (PAGE // 2)
    store.write_bytes(bytes(image))
    rig = start_rig(store=store)
    stored = rig.client.stored_trajectory()
    assert stored.name == "previous" and stored.point_count == 40
    rig.tap.wait_for(lambda latch: codes(latch) == digits[0], timeout=5)  # and it plays at boot


def test_a_learned_trajectory_is_replaced_only_when_asked(start_rig, tmp_path):
    client = start_rig(store=tmp_path / "flash.bin").client
    targets, digits = commands(5)
    client.load_digit_trajectory(targets, digits)
    client.store_trajectory(name="learned", learned=LEARNED)
    client.load_trajectory("circle", centre=(0, 0, -185), radius=20)
    with pytest.raises(RigError, match="ERR_STORE_OCCUPIED"):
        client.store_trajectory()
    with pytest.raises(RigError, match="ERR_STORE_OCCUPIED"):  # nor by protocol 1's start_at_boot
        client.load_trajectory("circle", centre=(0, 0, -185), radius=20, start_at_boot=True)
    assert client.stored_trajectory().name == "learned"
    client.store_trajectory(replace=True, name="circle")
    assert client.stored_trajectory().kind == rig_pb2.TRAJECTORY_KIND_TARGETS
    client.clear_boot_trajectory()
    assert client.stored_trajectory() is None
    with pytest.raises(RigError, match="ERR_NO_TRAJECTORY"):
        client.play_stored()


def test_play_stored_is_busy_while_the_power_up_playback_runs_and_an_estop_stops_it(start_rig, tmp_path):
    store = tmp_path / "flash.bin"
    rig = start_rig(store=store)
    targets, digits = commands(20)
    rig.client.load_digit_trajectory(targets, digits, dwell_ms=2000)
    rig.client.store_trajectory(boot=True)
    rig = restart(start_rig, rig, store)
    client = rig.client
    assert client.status().playback == rig_pb2.PLAYBACK_PLAYING and client.status().from_store
    with pytest.raises(RigError, match="ERR_BUSY"):
        client.play_stored()
    client.stop()
    client.play_stored()
    status = client.status()
    assert status.playback == rig_pb2.PLAYBACK_PLAYING and status.point_index == 0
    client.estop()
    status = client.status()
    assert status.fault == rig_pb2.FAULT_ESTOP and status.playback == rig_pb2.PLAYBACK_IDLE
    assert list(status.digits) == [0, 0, 0]
    rig.tap.wait_for(lambda latch: codes(latch) == (0, 0, 0), timeout=2,
                     after=len(rig.tap.latches()) - 1)
    with pytest.raises(RigError, match="ERR_FAULT"):
        client.play_stored()


def test_the_client_checks_what_it_sends(start_rig):
    client = start_rig().client
    with pytest.raises(ValueError, match="digits\\[1\\]\\[0\\] \\(digit\\) must be an integer 0-255"):
        client.load_digit_trajectory([(0, 0, 0), (1, 1, 1)], [(1, 2, 3), (256, 0, 0)])
    with pytest.raises(ValueError, match="2 targets but 1 digit rows"):
        client.load_digit_trajectory([(0, 0, 0), (1, 1, 1)], [(1, 2, 3)])
    with pytest.raises(ValueError, match="kept_pass must be an integer 0-5"):
        client.store_trajectory(learned={**LEARNED, "kept_pass": 6})
    with pytest.raises(ValueError, match="0 <= mean <= max"):
        client.store_trajectory(learned={**LEARNED, "error_max_mm": 1.0})
    assert board_label("Figure-8 – learned on the rig") == "Figure-8 _ lear"
    client.load_digit_trajectory([(0, 0, 0)], [(1, 2, 3)])
    with pytest.raises(RigError, match="ERR_STORAGE"):  # no --store: nothing is kept
        client.store_trajectory()
    assert client.info().stored_capacity == 0


def test_a_stored_trajectory_survives_a_restart_while_a_client_never_connects(start_rig, tmp_path):
    store = tmp_path / "flash.bin"
    rig = start_rig(store=store)
    targets, digits = commands(2)
    rig.client.load_digit_trajectory(targets, digits, dwell_ms=200)
    rig.client.store_trajectory(boot=True)
    rig = restart(start_rig, rig, store, connect=False)
    played(rig.tap, digits)  # both points, then vented at the end
    client = RigClient(rig.due.pty_path, timeout=2.0)
    try:
        assert client.status().playback == rig_pb2.PLAYBACK_DONE
    finally:
        client.close()
