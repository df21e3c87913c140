"""How every command that can move a valve ends: one rule, in one place.

A command adopts it by doing its valve-moving work inside `valve_session`:

    from host.rig.valve_session import valve_session

    with valve_session(client, "host play", time_scale=client.time_scale) as valves:
        client.set_digits(...)              # hosted work: the host holds the valves
        with valves.standalone():           # the board plays a standalone trajectory itself
            play_standalone(...)
        valves.keep_outputs("...")          # only where the command's normal end leaves them

and by running under the `host` command's `stop_on_signals()` (host.cli.main installs it for
every command; valve_session installs it itself when nobody has). The rule:

- **SIGINT, SIGTERM**: an explicit stop by a person or the system. The host vents, which also
  stops any playback, standalone included; the command ends with one line and exit 130 / 143.
- **SIGHUP** (the terminal or the SSH session went away): the host going away. Hosted work
  vents, exit 129; inside `valves.standalone()` the board plays on to the end (exit 129).
- **An e-stop or a vent from a second terminal** (`host estop` / `host vent` through the port's
  control socket, host.rig.control): the board has stopped already; the command stops with one
  line naming it (exit 2) and vents again.
- **An error** (a lost link, a tracker failure, a board refusal) or **the normal end**: vent,
  except after `keep_outputs()` (`host play --detach`, `host set-digits` without `--hold`).
- **kill -9, a power cut of the host**: nothing the host can do. A hosted session vents at the
  board's link timeout; a standalone playback plays on to its end.
- **The link timeout**: with `time_scale`, the session checks that the board's clock runs at
  that speed, leases the link timeout the host's heartbeat needs at that clock
  (host.rig.link_timeout) and ends the lease at its end. The board ends a lease by itself at a
  link loss and at the end of a standalone playback, so `valves.standalone()` takes it again
  after the playback.

The stop arrives as `Stopped` (a BaseException, like KeyboardInterrupt, so that no `except
Exception` swallows it), raised once in the main thread wherever it was; later signals are
ignored, so the vent that follows cannot be cut short. `host.cli.main` prints `Stopped.line()`
and exits with `Stopped.exit_code`. A library caller (the acquisition session) may catch
`Stopped` to record the stop; it must raise it again (with `outcome` set, if it likes) so the
command ends with its exit code.
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

from host.rig.link_timeout import check_time_scale, link_timeout_for

EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
EXIT_CONTROL_STOP = 2      # an e-stop or vent from a second terminal stopped the command
SIGNAL_NAMES = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM", signal.SIGHUP: "SIGHUP"}
SIGNAL_CAUSES = {signal.SIGINT: "interrupted (Ctrl-C)", signal.SIGTERM: "terminated (SIGTERM)",
                 signal.SIGHUP: "hung up (SIGHUP: the terminal went away)"}
# The signal the control socket's thread interrupts the main thread with: a real signal wakes a
# main thread that sleeps or waits, which a flag it checks later would not.
CONTROL_SIGNAL = signal.SIGUSR1


class Stopped(BaseException):
    """The command was stopped: a signal, or an e-stop / vent from another terminal.

    signal_name: "SIGINT", "SIGTERM", "SIGHUP", or None for a stop through the control socket;
    cause: what stopped it, for a person; exit_code: what the command exits with; outcome: what
    became of the valves (set by the session that handled it)."""

    def __init__(self, cause: str, exit_code: int, signal_name: str | None = None):
        super().__init__(cause)
        self.cause = cause
        self.exit_code = exit_code
        self.signal_name = signal_name
        self.outcome: str | None = None
        self.command: str | None = None

    def line(self) -> str:
        what = f"{self.command}: " if self.command else ""
        return f"{what}stopped: {self.cause}" + (f"; {self.outcome}" if self.outcome else "")


class _SignalStops:
    """The process's handlers for SIGINT, SIGTERM, SIGHUP (and CONTROL_SIGNAL). The first stop
    raises Stopped in the main thread; every later one is ignored, so the session that handles
    the first can vent without being cut short (and a second Ctrl-C cannot leave the valves
    pressurised half-way through the vent)."""

    def __init__(self):
        self._depth = 0
        self._previous = {}
        self._first: Stopped | None = None
        self.control_cause: str | None = None
        self._lock = threading.Lock()

    @property
    def installed(self) -> bool:
        return self._depth > 0

    def install(self) -> bool:
        """Install the handlers (main thread only); False where signals cannot be handled."""
        if threading.current_thread() is not threading.main_thread():
            return False
        if self._depth == 0:
            self._first = None
            self.control_cause = None
            for signum in (*EXIT_CODES, CONTROL_SIGNAL):
                self._previous[signum] = signal.signal(signum, self._handle)
        self._depth += 1
        return True

    def uninstall(self) -> None:
        self._depth -= 1
        if self._depth == 0:
            for signum, previous in self._previous.items():
                signal.signal(signum, previous)
            self._previous.clear()

    def _handle(self, signum, frame):
        if self._first is not None:
            return  # already stopping: the first stop decides how the command ends
        if signum == CONTROL_SIGNAL:
            with self._lock:
                cause = self.control_cause
            if cause is None:
                return  # a SIGUSR1 from someone else: not a stop
            stop = Stopped(cause, EXIT_CONTROL_STOP)
        else:
            stop = Stopped(SIGNAL_CAUSES[signum], EXIT_CODES[signum], SIGNAL_NAMES[signum])
        self._first = stop
        raise stop

    def stop_from_control(self, cause: str) -> None:
        """From the control socket's thread: stop the main thread's command."""
        with self._lock:
            if self.control_cause is not None or not self.installed:
                return
            self.control_cause = cause
        signal.pthread_kill(threading.main_thread().ident, CONTROL_SIGNAL)


_STOPS = _SignalStops()


@contextmanager
def stop_on_signals():
    """SIGINT, SIGTERM, SIGHUP (and a stop through the control socket) raise Stopped in the
    main thread while this is entered; nestable. host.cli.main runs every command in it."""
    installed = _STOPS.install()
    try:
        yield
    finally:
        if installed:
            _STOPS.uninstall()


CONTROL_CAUSES = {"estop": "emergency stop from another terminal (host estop{pid}): the board "
                           "latched FAULT_ESTOP (host clear-fault leaves it)",
                  "vent": "vent from another terminal (host vent{pid})"}


class ValveSession:
    """What valve_session yields: see the module doc."""

    def __init__(self, client, command: str, time_scale: float | None):
        self.client = client
        self.command = command
        self.time_scale = time_scale
        self.lease_ms: int | None = None     # the link timeout leased now (None: none)
        self.configured_ms: int | None = None
        self._standalone = False
        self._keep: str | None = None
        self.outcome: str | None = None   # what became of the valves, once the session ended

    # ------------------------------------------------------------------ what the command says
    @contextmanager
    def standalone(self):
        """Around a standalone playback: SIGHUP in here leaves it playing. The board ends a
        lease at the end of the playback; it is taken again after."""
        self._standalone = True
        yield  # a stop or an error leaves the flag set: the session's end must know where it struck
        self._standalone = False
        self._lease()

    def keep_outputs(self, reason: str) -> None:
        """The command's normal end leaves the outputs as they are (signals still vent)."""
        self._keep = reason

    # ------------------------------------------------------------------ the link timeout
    def _lease(self) -> None:
        """Lease the link timeout a heartbeat at this time scale needs (none when the
        configured one is long enough)."""
        if self.time_scale is None:
            return
        if self.lease_ms is None and self.configured_ms is None:  # the first time: the clock
            check_time_scale(self.client, self.time_scale)
        info = self.client.info()
        self.configured_ms = int(info.configured_link_timeout_ms or info.link_timeout_ms)
        needed = link_timeout_for(self.configured_ms, self.time_scale)
        if needed != self.configured_ms:
            self.client.lease_link_timeout(needed)
            self.lease_ms = needed

    def _end_lease(self) -> str | None:
        if self.lease_ms is None:
            return None
        try:
            self.client.end_link_timeout_lease()
        except Exception as error:  # noqa: BLE001 - the board ends it by itself at the link loss
            return (f"the link-timeout lease ends at the board's next link loss (could not end it: "
                    + "; ".join(str(error).splitlines()) + ")")
        self.lease_ms = None
        return None

    # ------------------------------------------------------------------ the end
    def _vent(self) -> tuple[str, bool]:
        try:
            self.client.send_raw(b"\x00")  # ends any frame a stop cut in half
            applied = self.client.vent()
        except Exception as error:  # noqa: BLE001 - the link may be gone: the board vents itself
            return ("could not vent from the host (" + "; ".join(str(error).splitlines())
                    + "): the board vents by itself at its link timeout"), False
        return "vented: digits " + " ".join(str(d) for d in applied.digits), True

    def _end(self, error: BaseException | None) -> tuple[str, bool]:
        """Vent (or not, by the rule) and end the lease: (what became of the valves, whether
        the host could do what the rule asks)."""
        stop = error if isinstance(error, Stopped) else None
        done = True
        if stop is not None and stop.signal_name == "SIGHUP" and self._standalone:
            outcome = "the board plays the standalone trajectory on to its end"
        elif error is None and self._keep is not None:
            outcome = self._keep
        else:
            outcome, done = self._vent()
        note = self._end_lease()
        self.outcome = outcome + (f"; {note}" if note else "")
        return self.outcome, done


@contextmanager
def valve_session(client, command: str, *, time_scale: float | None = None):
    """Run a valve-moving command's work under the rule of the module doc. `command` names it in
    the one line a stop prints ("host play"); `time_scale`: lease the link timeout the host's
    heartbeat needs on a board whose clock runs that many times real time (None: no lease)."""
    from host.rig.errors import RigLinkError
    session = ValveSession(client, command, time_scale)

    def on_stop(what, requester_pid):
        pid = f", pid {requester_pid}" if requester_pid else ""
        _STOPS.stop_from_control(CONTROL_CAUSES[what].format(pid=pid))

    def stopped(stop, outcome):
        stop.outcome = stop.outcome or outcome
        stop.command = stop.command or command
        return stop

    control = getattr(client, "control", None)
    with stop_on_signals():
        if control is not None:
            control.on_stop = on_stop
        finished = False
        try:
            try:
                session._lease()
                yield session
            except BaseException as error:
                outcome, _ = session._end(error)
                finished = True
                if isinstance(error, Stopped):
                    stopped(error, outcome)
                elif not outcome.startswith("vented"):
                    error.add_note(outcome)
                raise
            else:
                outcome, done = session._end(None)
                finished = True
                if not done:
                    raise RigLinkError(f"{command}: {outcome}")
        except Stopped as stop:
            if finished:
                raise
            # The one stop a process gets landed after the work, before or while the end ran:
            # end again (no later stop can interrupt this one).
            raise stopped(stop, session._end(stop)[0]) from None
        finally:
            if control is not None:
                control.on_stop = None
