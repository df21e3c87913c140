"""Static-sample acquisition on a rig (`host acquire`): a plan executed step by step on a board
(a real Due or the virtual one), the steady tip read from the tracker, every sample committed
durably as it is taken, resumable after any stop, exported as the data set `host train` reads.

- `sampling`: one sample's steady position from the tracker stream (fixed dwell or settling
  detection with a timeout; counts, spread, quality, drift; flags instead of guesses).
- `store`: the run file (SQLite, WAL, one fsynced transaction per sample; metadata, sessions).
- `runner`: one session: board checks, link timeout and heartbeat, the loop, venting on every
  stop, the command log of an external tracker.
- `export`: a run -> data set CSV (tags as columns, metadata as comments, the frame).

The thesis' run took 8000 samples at 5 s each (section 4.2.2.D): eleven hours at the robot.
"""
from host.acquisition.export import RunExport, export_run, write_flagged
from host.acquisition.runner import (BoardRefused, CommandLog, Session, SessionResult,
                                     board_identity, check_board_ready, command_log_path,
                                     differences, plan_sha256, tracker_identity, write_command_log)
from host.acquisition.sampling import SamplingSettings, SteadyReading, drift_speed, measure_steady
from host.acquisition.store import RunError, RunStore, Sample

__all__ = ["BoardRefused", "CommandLog", "RunError", "RunExport", "RunStore", "Sample",
           "SamplingSettings", "Session", "SessionResult", "SteadyReading",
           "board_identity", "check_board_ready", "command_log_path", "differences", "drift_speed", "export_run",
           "measure_steady", "plan_sha256", "tracker_identity", "write_command_log",
           "write_flagged"]
