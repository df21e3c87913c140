"""The README runs as written: its `host` command blocks, in order, in an empty temporary folder,
as a user types them (bash, the venv's `host` on the PATH), on the standing virtual rig the
README itself starts (`host virtual-rig ... &`). Every line must exit 0.

How to keep it so when you add to the README (its "Contributing" section says the same):

- A fenced block whose first command line starts with `host ` or `make ` is run; other blocks
  (the layout, Python) are not. One command per line, `\\` continues a line, `#` starts a
  comment, a line ending in `&` runs in the background until the doc-test ends (then SIGINT,
  and it must exit 0). BACKGROUND_READY says what such a command prints once it is ready.
- Markers, HTML comments on the lines right before a block's fence (several may be stacked):
    <!-- doc-test: skip (REASON) -->                 the block is not run (make, hardware)
    <!-- doc-test: skip-line "TEXT" (REASON) -->     its lines containing TEXT are not run
    <!-- doc-test: replace "OLD" "NEW" (REASON) -->  OLD becomes NEW in each of its lines: a
                                                     size override for a line that takes long
  A marker this test does not know fails it, so a typo cannot silently skip a check.
- PATH_SUBSTITUTIONS: README paths shared between runs (/tmp/rig0) become paths in the test's
  folder, so that test runs beside each other never meet.
- FIXTURES: the inputs a line expects that no earlier line makes (a user's measurements): file
  name -> a function writing it into the folder; each is written before the first line that
  names it. Add one for a new input.
- The whole doc-test takes about a minute on two cores (printed at the end); keep it under two
  with replace markers for long lines.
"""
from __future__ import annotations

import csv
import importlib.util
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from build_required import missing

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"
MARKER = re.compile(r"<!--\s*doc-test:\s*(?P<kind>[\w-]+)\s*(?P<rest>.*?)\s*-->")
QUOTED = re.compile(r'"((?:[^"\\]|\\.)*)"')
COMMAND_STARTS = ("host ", "make ")
PATH_SUBSTITUTIONS = {"/tmp/rig0": "{folder}/rig0"}
BACKGROUND_READY = {"host virtual-rig": "Ctrl-C stops it"}
LINE_TIMEOUT_S = 300


# ----------------------------------------------------------------------------- the README's blocks
@dataclass
class Block:
    line: int                 # the README line of the opening fence
    commands: list[str]       # one per command, continuations joined
    skip: str | None = None   # the reason when the whole block is not run
    skip_lines: list[tuple[str, str]] = field(default_factory=list)
    replacements: list[tuple[str, str]] = field(default_factory=list)


def _quoted(rest, count, where):
    values = [v.replace('\\"', '"') for v in QUOTED.findall(rest)]
    if len(values) < count:
        raise ValueError(f"README.md:{where}: the marker needs {count} quoted value(s): {rest!r}")
    return values[:count]


def readme_blocks(text: str) -> list[Block]:
    """The command blocks of the README with the markers before each."""
    lines = text.splitlines()
    blocks, pending, i = [], [], 0
    while i < len(lines):
        stripped = lines[i].strip()
        marker = MARKER.fullmatch(stripped)
        if marker:
            pending.append((i + 1, marker.group("kind"), marker.group("rest")))
        elif stripped.startswith("```"):
            start = i
            body = []
            i += 1
            while i < len(lines) and not lines[i].strip().startswith("```"):
                body.append(lines[i])
                i += 1
            commands = _commands(body)
            if commands and commands[0].startswith(COMMAND_STARTS):
                block = Block(start + 1, commands)
                for where, kind, rest in pending:
                    if kind == "skip":
                        block.skip = rest.strip("() ") or "no reason given"
                    elif kind == "skip-line":
                        block.skip_lines.append((_quoted(rest, 1, where)[0], rest))
                    elif kind == "replace":
                        block.replacements.append(tuple(_quoted(rest, 2, where)))
                    else:
                        raise ValueError(f"README.md:{where}: unknown doc-test marker {kind!r}")
                blocks.append(block)
            elif pending:
                raise ValueError(f"README.md:{pending[0][0]}: a doc-test marker before a block "
                                 "that is no command block")
            pending = []
        elif stripped:
            pending = []  # a marker belongs to the block right after it
        i += 1
    return blocks


def _commands(body: list[str]) -> list[str]:
    commands, current = [], ""
    for raw in body:
        line = raw.strip()
        if not line and not current:
            continue
        if line.endswith("\\"):
            current += line[:-1].strip() + " "
            continue
        commands.append((current + line).strip())
        current = ""
    return [c for c in commands if c]


def _without_comment(command: str) -> str:
    return re.split(r"\s#", command, maxsplit=1)[0].strip()


# ----------------------------------------------------------------------------- fixtures
def _pairs(folder: Path):
    """Gauge readings: eq. 4.1's line with 2 mbar of noise."""
    rng = np.random.default_rng(0)
    digits = np.arange(0, 83, 8)
    bar = 0.00604 * digits + 0.0025 + rng.normal(0, 0.002, digits.size)
    rows = ["digit,bar"] + [f"{d},{max(b, 0):.4f}" for d, b in zip(digits, bar)]
    (folder / "pairs.csv").write_text("\n".join(rows) + "\n")


def _points(folder: Path):
    """Four reference points measured in the tracker frame and in the robot base frame."""
    angle = np.deg2rad(30)
    rotation = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0],
                         [0, 0, 1]])
    tracker = np.array([[0, 0, -150], [50, 0, -160], [0, 60, -170], [30, 30, -220.0]])
    base = tracker @ rotation.T + [10.0, -5.0, 2.0]
    with open(folder / "points.csv", "w", newline="") as handle:
        out = csv.writer(handle, lineterminator="\n")
        out.writerow(["name", "tracker_x", "tracker_y", "tracker_z", "base_x", "base_y", "base_z"])
        for k, (t, b) in enumerate(zip(tracker, base)):
            out.writerow([f"P{k}", *(f"{v:.3f}" for v in t), *(f"{v:.3f}" for v in b)])


def _capture(folder: Path):
    """A small optical mocap capture (three markers on the tip, 12 steps of 5 s) and the
    command log host acquire --tracker external writes beside it."""
    spec = importlib.util.spec_from_file_location(
        "c3d_synthetic", REPO / "tests" / "tracking" / "c3d_synthetic.py")
    synthetic = sys.modules.setdefault("c3d_synthetic", importlib.util.module_from_spec(spec))
    spec.loader.exec_module(synthetic)
    rng = np.random.default_rng(1)
    steps, dwell, lead_in, rate = 12, 5.0, 3.0, synthetic.RATE_HZ
    digits = rng.integers(0, 83, size=(steps, 3))
    steady = synthetic.tip_of(digits)
    command_s = lead_in + dwell * np.arange(steps)
    t = np.arange(int((command_s[-1] + dwell + 2.0) * rate)) / rate
    tip = np.tile(synthetic.tip_of(np.zeros((1, 3))), (len(t), 1))
    previous = tip[0].copy()
    for k in range(steps):
        tip += (steady[k] - previous) * synthetic.step_response(t - command_s[k] - 0.06)[:, None]
        previous = steady[k]
    angles = np.deg2rad([90.0, 210.0, 330.0])
    offsets = 20.0 * np.stack([np.cos(angles), np.sin(angles), np.zeros(3)], axis=1)
    markers = tip[:, None, :] + offsets + rng.normal(0, 0.15, size=(len(t), 3, 3))
    synthetic.write_c3d(folder / "capture.c3d", markers, np.ones((len(t), 3), dtype=bool))
    lines = ["# capture start 2024-01-01T00:00:00.000000Z; t_s: seconds from it", "step,u0,u1,u2,t_s"]
    lines += [f"{k},{','.join(map(str, digits[k]))},{command_s[k]:.3f}" for k in range(steps)]
    (folder / "run.commands-1.csv").write_text("\n".join(lines) + "\n")


FIXTURES = {"pairs.csv": _pairs, "points.csv": _points, "capture.c3d": _capture}


# ----------------------------------------------------------------------------- the run
@pytest.fixture(scope="module")
def virtual_due_binary():
    from host.rig.virtual_due import VirtualDueNotBuilt, find_binary
    try:
        return find_binary()
    except VirtualDueNotBuilt as error:
        missing(str(error))


def _environment(folder: Path) -> dict:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["XDG_RUNTIME_DIR"] = str(folder)  # the control sockets of this run stay in its folder
    return env


def test_the_readme_blocks_parse_and_every_marker_is_known():
    blocks = readme_blocks(README.read_text())
    run = [b for b in blocks if b.skip is None]
    assert run and all(b.commands[0].startswith("host ") for b in run)
    # what must never run in a test: the make lines, flashing, the Due's port, the Aurora
    for block in run:
        for command in block.commands:
            assert not command.startswith("make "), (block.line, command)
            for hardware in ("host flash", "/dev/ttyACM0", "--tracker aurora"):
                assert hardware not in command or any(text in command for text, _ in block.skip_lines), \
                    f"README.md:{block.line}: {command!r} needs a doc-test: skip marker"
    with pytest.raises(ValueError, match="unknown doc-test marker 'skipp'"):
        readme_blocks("<!-- doc-test: skipp (typo) -->\n```\nhost demo\n```\n")
    replaced = readme_blocks('<!-- doc-test: replace "a b" "c" (why) -->\n```\nhost a b\n```\n')
    assert replaced[0].replacements == [("a b", "c")]


@pytest.mark.timeout(900)
def test_the_readme_runs_as_written(tmp_path, virtual_due_binary):
    folder = tmp_path
    env = _environment(folder)
    made = set()
    background = []
    timings = []
    started = time.monotonic()
    try:
        for block in readme_blocks(README.read_text()):
            if block.skip is not None:
                continue
            for written in block.commands:
                if any(text in written for text, _ in block.skip_lines):
                    continue
                command = written
                for old, new in block.replacements:
                    command = command.replace(old, new)
                for old, new in PATH_SUBSTITUTIONS.items():
                    command = command.replace(old, new.format(folder=folder))
                for name, make in FIXTURES.items():
                    if name not in made and re.search(rf"(^|[\s=]){re.escape(name)}(\s|$)", command):
                        make(folder)
                        made.add(name)
                line = _without_comment(command)
                began = time.monotonic()
                if line.endswith("&"):
                    background.append(_start_background(line[:-1].strip(), folder, env))
                    continue
                done = subprocess.run(["bash", "-c", command], cwd=folder, env=env, text=True,
                                      capture_output=True, timeout=LINE_TIMEOUT_S)
                timings.append((time.monotonic() - began, written))
                assert done.returncode == 0, (
                    f"README.md:{block.line}: `{written}` exited {done.returncode}\n"
                    f"ran: {command}\nstdout:\n{done.stdout[-3000:]}\nstderr:\n{done.stderr[-3000:]}")
    finally:
        for process, line in background:
            _stop_background(process, line)
    total = time.monotonic() - started
    slowest = ", ".join(f"{s:.1f} s {c.split()[1]}" for s, c in sorted(timings, reverse=True)[:5])
    print(f"README doc-test: {len(timings)} lines in {total:.0f} s (slowest: {slowest})")


def _start_background(line: str, folder: Path, env: dict):
    log = open(folder / f"background-{len(os.listdir(folder))}.log", "w+")
    process = subprocess.Popen(shlex.split(line), cwd=folder, env=env, stdout=log,
                               stderr=subprocess.STDOUT, text=True)
    ready = next((text for start, text in BACKGROUND_READY.items() if line.startswith(start)), None)
    deadline = time.monotonic() + 30
    while ready is not None:
        log.seek(0)
        if ready in log.read():
            break
        assert process.poll() is None, f"`{line}` exited {process.returncode}: {_read(log)}"
        assert time.monotonic() < deadline, f"`{line}` did not print {ready!r}: {_read(log)}"
        time.sleep(0.05)
    return process, (line, log)


def _stop_background(process, what):
    line, log = what
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    output = _read(log)
    log.close()
    assert process.returncode == 0, f"`{line}` ended with {process.returncode}: {output}"


def _read(log) -> str:
    log.seek(0)
    return log.read()[-3000:]
