"""Streamed playback on a board that vented for link loss in the middle of a dwell: the point
is flagged and left out of the errors, not measured as if the robot had held its digits."""
import numpy as np

from host.playback import Trajectory, play_streamed, summarize
from host.rig import rig_pb2
from host.tracking.base import TrackerReading


class VentingBoard:
    """Answers set_digits; reports a link loss during the dwell of point `lost_at`."""

    def __init__(self, lost_at):
        self.lost_at, self.point, self.vented = lost_at, -1, False

    def set_digits(self, digits):
        self.point += 1
        return rig_pb2.DigitsApplied(digits=digits)

    def drain_telemetry(self):
        if self.point != self.lost_at:
            return []
        return [rig_pb2.Telemetry(uptime_ms=1, link_lost=True)]

    def vent(self):
        self.vented = True


class StillTracker:
    def read(self):
        return TrackerReading(0.0, np.array([1.0, 2.0, 3.0]), True)


def test_a_point_whose_dwell_saw_a_link_loss_is_flagged_and_left_out():
    targets = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 4.0], [1.0, 2.0, 3.0]])
    board = VentingBoard(lost_at=1)
    points = play_streamed(board, StillTracker(), Trajectory("line", targets),
                           np.full((3, 3), 10), dwell_ms=2000, time_scale=10.0)  # 0.2 s real each
    assert [p.status for p in points] == ["ok", "link lost", "ok"]
    summary = summarize(points)
    assert summary["measured"] == 2 and summary["flagged"] == 1 and summary["max_mm"] == 0.0
    assert board.vented  # the host vents at the end, whatever happened
