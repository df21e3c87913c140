"""The processes this test session started, read from /proc: no other process on the machine is
looked at (other test suites may run beside this one).

A process counts as this session's when it descends from the pytest process, or when it
carries SESSION_MARKER in its environment with this session's value (every child inherits it,
so a virtual Due orphaned by a killed `host` process, which init has adopted, still counts)."""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

SESSION_MARKER = "SOFTARM_TEST_SESSION"


@dataclass(frozen=True)
class Process:
    pid: int
    parent: int
    state: str
    command: str


def read_process(pid: int) -> Process | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        command = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return None  # gone meanwhile
    # pid (comm) state ppid ...: comm may hold spaces and parentheses, so split after the last ')'
    state, parent = stat[stat.rindex(")") + 2:].split()[:2]
    return Process(pid, int(parent), state, command.strip())


def _marker(pid: int) -> str | None:
    try:
        environ = Path(f"/proc/{pid}/environ").read_bytes()
    except OSError:
        return None
    for entry in environ.split(b"\0"):
        if entry.startswith(SESSION_MARKER.encode() + b"="):
            return entry.split(b"=", 1)[1].decode()
    return None


def session_processes(root: int, marker: str) -> list[Process]:
    """Living (not zombie) processes of this session, the root (pytest) itself left out."""
    table = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            process = read_process(int(entry))
            if process is not None:
                table[process.pid] = process
    ours = []
    for process in table.values():
        if process.pid == root or process.state == "Z":
            continue
        ancestor, seen = process.parent, set()
        while ancestor not in (0, 1, root) and ancestor in table and ancestor not in seen:
            seen.add(ancestor)
            ancestor = table[ancestor].parent
        if ancestor == root or _marker(process.pid) == marker:
            ours.append(process)
    return ours


def children(pid: int) -> list[Process]:
    """The direct children of pid."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            process = read_process(int(entry))
            if process is not None and process.parent == pid and process.state != "Z":
                found.append(process)
    return found
