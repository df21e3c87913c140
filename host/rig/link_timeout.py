"""The board's link timeout as a host session should have it (no imports at module level: the
CLI reads the range when it builds its help).

The board vents when the host is silent for its link timeout, counted on its own clock; a
virtual Due at --time-scale K runs that clock K times faster than real time. A session that
needs a longer timeout than the board's configured one leases it for itself (SetLimits.
link_timeout_lease_ms, proto/README.md "The link-timeout lease"): the board ends a lease by
itself at the first link loss, so a host that dies cannot leave it raised for the next one."""
import math
import time

from host.firmware_constants import MAX_LINK_TIMEOUT_MS, MIN_LINK_TIMEOUT_MS

# What the board's set_limits accepts (board ms; proto/README.md).
LINK_TIMEOUT_RANGE_MS = (MIN_LINK_TIMEOUT_MS, MAX_LINK_TIMEOUT_MS)
# Below this much real time a busy host (a garbage collection, the other processes on two
# cores) can miss the timeout, and the board vents in the middle of a measurement.
MIN_REAL_LINK_TIMEOUT_S = 0.25
# How long the board's clock is watched to tell its speed, and how far the speed may be off
# --time-scale before it is refused (request latencies blur a short window; a clock at the
# wrong scale is off by the ratio of two scales, 50 for a virtual rig read at time scale 1).
CLOCK_CHECK_S = 0.15
CLOCK_TOLERANCE = 3.0


def link_timeout_for(found_ms: int, time_scale: float) -> int:
    """The link timeout (board ms) a session at this time scale should use: the board's own
    when it lasts at least MIN_REAL_LINK_TIMEOUT_S of real time, else the shortest that does
    (within the board's range). On the Due (time scale 1) the board's own."""
    if found_ms / 1000.0 / time_scale >= MIN_REAL_LINK_TIMEOUT_S:
        return int(found_ms)
    needed = int(math.ceil(MIN_REAL_LINK_TIMEOUT_S * time_scale * 1000.0))
    return max(LINK_TIMEOUT_RANGE_MS[0], min(LINK_TIMEOUT_RANGE_MS[1], needed))


def measured_time_scale(client, seconds: float = CLOCK_CHECK_S) -> float:
    """How many times real time the board's clock runs: its uptime over `seconds` of ours."""
    first = client.status().uptime_ms
    started = time.monotonic()
    time.sleep(seconds)
    second = client.status().uptime_ms
    elapsed = time.monotonic() - started
    return ((second - first) % 2**32) / 1000.0 / elapsed


def check_time_scale(client, time_scale: float) -> None:
    """ValueError, naming the scale the board runs at, when its clock is far from `time_scale`
    (every dwell, link timeout and heartbeat the host computes would be wrong)."""
    measured = measured_time_scale(client)
    if not 1 / CLOCK_TOLERANCE <= measured / time_scale <= CLOCK_TOLERANCE:
        shown = f"{measured:.2g}" if measured < 10 else f"{round(measured):d}"
        raise TimeScaleMismatch(
            f"--time-scale {time_scale:g}: the board's clock runs about {shown} times real time "
            f"(measured over {CLOCK_CHECK_S:g} s); give the board's (host virtual-rig prints it; "
            "a Due runs at 1)")


class TimeScaleMismatch(ValueError):
    """--time-scale does not match the board's clock."""
