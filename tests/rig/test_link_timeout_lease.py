"""No crash leaves the board with a raised link timeout (issue: the lease). A command that needs
a longer link timeout at a fast clock leases it, and the board ends the lease by itself: a
`host play` killed with kill -9 mid-run leaves the board on its configured 2000 ms once it has
vented for the link loss, a standalone playback ends the lease it ran under, a clean end
ends it from the host. Info and Status show the configured timeout and the one in force."""
import signal

import pytest

from fake_board import fake_board  # noqa: F401 (fixture)
from host.cli import main
from host.rig import rig_pb2
from host.rig.client import RigClient
from host.rig.errors import RigError
from rig_process import host_process, pressurised, start_standing_rig, wait_until

TIME_SCALE = 50
LEASE_MS = 12500  # what 2000 board ms need at this scale to last 0.25 s of real time
CIRCLE = ["circle", "--centre", "0", "0", "-185", "--radius", "30", "--rotation-x", "10",
          "--spacing", "15"]


@pytest.fixture(scope="module")
def rig(virtual_due_binary, tmp_path_factory):
    standing = start_standing_rig(virtual_due_binary, tmp_path_factory.mktemp("lease"), TIME_SCALE)
    yield standing
    standing.close()


@pytest.fixture
def board(rig):
    rig.reset()
    yield rig
    rig.reset()


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lease_model")
    data, model = folder / "data.csv", folder / "model.json"
    assert main(["simulate", "module", "--levels", "10", "--out", str(data)]) == 0
    assert main(["train", str(data), "--clusters", "1", "--order", "3", "--out", str(model)]) == 0
    return model


def play(board, tmp_path, *extra):
    return host_process("play", *CIRCLE, "--dwell-ms", 5000, "--port", board.port,
                        "--time-scale", TIME_SCALE, "--tracker", board.tracker, "--no-progress",
                        "--out", tmp_path / "run", *extra)


def leased_status(board):
    """The board's Status once a lease holds (read through the holder's control socket)."""
    from host.rig import control
    wait_until(lambda: control.socket_path(board.port).exists(), what="the holder")
    return control.request(board.port, "status", timeout_s=1.0)["status"]


def test_a_killed_streamed_play_leaves_the_configured_timeout_after_the_link_loss(
        board, model, tmp_path):
    process = play(board, tmp_path, "--mode", "streamed", "--model", model)
    try:
        board.wait_for_latch(pressurised, after=len(board.tap.latches()))
        during = leased_status(board)
        seen = len(board.tap.latches())
        process.send_signal(signal.SIGKILL)
        process.wait(10)
    finally:
        process.kill()
    assert during.link_timeout_leased and during.link_timeout_ms == LEASE_MS
    assert during.configured_link_timeout_ms == 2000
    board.wait_for_latch(lambda latch: not pressurised(latch), after=seen - 1)  # the board vented
    status = board.status()
    assert status.link_lost and list(status.digits) == [0, 0, 0] and board.held() == (0, 0, 0)
    # it used to stay at 12,500 ms: now the lease ended with the link loss
    assert not status.link_timeout_leased and status.link_timeout_ms == 2000
    assert status.lease_end == rig_pb2.LEASE_END_LINK_LOSS


def test_a_killed_standalone_play_plays_on_and_its_end_ends_the_lease(board, tmp_path):
    process = play(board, tmp_path)
    try:
        board.wait_for_latch(pressurised, after=len(board.tap.latches()))
        assert leased_status(board).link_timeout_leased
        process.send_signal(signal.SIGKILL)
        process.wait(10)
    finally:
        process.kill()
    status = board.status()
    assert status.playback == rig_pb2.PLAYBACK_PLAYING and status.link_timeout_leased
    wait_until(lambda: board.status().playback == rig_pb2.PLAYBACK_DONE, timeout=20,
               what="the end of the standalone playback")
    status = board.status()
    assert not status.link_timeout_leased and status.link_timeout_ms == 2000
    assert status.lease_end == rig_pb2.LEASE_END_PLAYBACK


def test_a_clean_play_ends_its_lease_and_records_both_timeouts(board, model, tmp_path, capsys):
    code = main(["play", *CIRCLE, "--mode", "both", "--model", str(model), "--dwell-ms", "2000",
                 "--port", board.port, "--time-scale", str(TIME_SCALE), "--tracker", board.tracker,
                 "--no-progress", "--out", str(tmp_path / "run")])
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"link timeout {LEASE_MS} board ms for this run" in out
    status = board.status()
    assert not status.link_timeout_leased and status.lease_end == rig_pb2.LEASE_END_HOST
    assert status.link_timeout_ms == 2000


def test_set_limits_sets_the_configured_timeout_and_status_shows_both(board, capsys):
    assert main(["set-limits", "--link-timeout-ms", "3000", "--port", board.port]) == 0
    capsys.readouterr()
    client = RigClient(board.port, time_scale=TIME_SCALE, control=False)
    try:
        info = client.lease_link_timeout(40000)
        assert (info.link_timeout_ms, info.configured_link_timeout_ms) == (40000, 3000)
        assert info.link_timeout_leased
    finally:
        client.close()  # not the context manager: the lease is left to the board
    assert main(["status", "--port", board.port]) == 0
    out = capsys.readouterr().out
    assert "timeout 40000 ms (leased for a run; configured 3000 ms)" in out
    client = RigClient(board.port, time_scale=TIME_SCALE, control=False)
    try:
        info = client.end_link_timeout_lease()
        assert (info.link_timeout_ms, info.link_timeout_leased) == (3000, False)
        client.set_limits([], 2000)
    finally:
        client.close()


def test_a_board_of_protocol_1_is_told_apart(fake_board):
    board = fake_board()  # answers set_limits with an Info that says nothing of a lease
    client = RigClient(board.path, timeout=1.0, control=False)
    try:
        with pytest.raises(RigError, match="ERR_UNSUPPORTED") as refused:
            client.lease_link_timeout(5000)
        assert refused.value.__notes__ == ["the board speaks protocol 0; a link-timeout lease "
                                           "needs protocol 2 (update its firmware)"]
    finally:
        client.close()
    sent = [r.set_limits for r in board.requests if r.WhichOneof("body") == "set_limits"]
    assert sent[0].link_timeout_lease_ms == 5000 and sent[0].link_timeout_ms == 0
