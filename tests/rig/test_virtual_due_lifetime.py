"""The virtual Due does not outlive its parent, and one board owns a flash file (issue: virtual
Due lifetime). A kill -9 of `host virtual-rig` or of `host acquire --virtual` used to leave the
virtual Due running for its --max-runtime-s (a day); now it reads the end of a pipe from its
parent and vents and exits. Its store file is locked: a second rig on it is refused in one
line, as is a store that is not a flash image."""
import os
import signal
import time

import pytest

from host.cli import main
from host.plans import grid_plan, save_plan
from host.rig.virtual_due import VirtualDue
from process_table import children, read_process
from rig_process import host_process, wait_until


def virtual_due_of(process):
    """The pid of the virtual Due a `host` process started (its child)."""
    found = []

    def started():
        found[:] = [p.pid for p in children(process.pid) if "virtual_due" in p.command]
        return bool(found)

    wait_until(started, process, what="the virtual Due")
    return found[0]


def gone(pid):
    process = read_process(pid)
    return process is None or process.state == "Z"


@pytest.mark.parametrize("argv", [
    ["virtual-rig", "--time-scale", "50"],
    ["acquire", "PLAN", "--out", "RUN", "--virtual", "--time-scale", "20", "--no-progress"],
], ids=["virtual-rig", "acquire --virtual"])
def test_the_virtual_due_ends_when_its_parent_is_killed(argv, tmp_path, virtual_due_binary):
    plan = tmp_path / "plan.csv"
    save_plan(grid_plan([82, 82, 82], 5), plan)  # 125 steps x 0.25 s real: still running
    argv = [str(plan) if a == "PLAN" else str(tmp_path / "run.sqlite") if a == "RUN" else a
            for a in argv]
    process = host_process(*argv, env={"RIG_VIRTUAL_DUE": str(virtual_due_binary)})
    try:
        due = virtual_due_of(process)
        if argv[0] == "acquire":
            wait_until(lambda: (tmp_path / "run.sqlite").exists(), process, what="the first sample")
        process.send_signal(signal.SIGKILL)
        process.wait(10)
    finally:
        process.kill()
        process.communicate()
    wait_until(lambda: gone(due), timeout=5, what=f"the virtual Due (pid {due}) to exit")


def test_a_virtual_due_whose_parent_pipe_closes_vents_and_exits(virtual_due_binary, start_rig):
    rig = start_rig(connect=True)
    rig.client.set_digits([40, 40, 40])
    rig.client.close()
    rig.client = None
    os.close(rig.due._parent_end)  # as the kernel does when the parent dies
    rig.due._parent_end = None
    deadline = time.monotonic() + 5
    while rig.due.returncode is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rig.due.returncode == 0
    assert rig.tap.latest().codes[:3] == (0, 0, 0)  # it vented on the way out


def test_one_virtual_due_per_store_file_and_a_store_that_is_no_flash_image(
        tmp_path, virtual_due_binary, capsys, monkeypatch):
    store = tmp_path / "rig.flash"
    first = VirtualDue(binary=virtual_due_binary, store=store, max_runtime_s=60)
    first.start()
    try:
        monkeypatch.setenv("RIG_VIRTUAL_DUE", str(virtual_due_binary))
        assert main(["virtual-rig", "--store", str(store), "--max-runtime-s", "30"]) == 2
        err = capsys.readouterr().err.strip()
        assert err == (f"error: virtual_due: --store {store}: in use by another virtual Due (one board per "
                       "flash file) (exited with code 2)"), err
    finally:
        first.stop()
    plain = tmp_path / "plainfile"
    plain.write_text("not a flash image\n")
    assert main(["virtual-rig", "--store", str(plain), "--max-runtime-s", "30"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"error: virtual_due: --store {plain}: 18 bytes, not a flash image of 262144 bytes "
                   "(exited with code 2)"), err
    # the first rig gone, its store is free again
    again = VirtualDue(binary=virtual_due_binary, store=store, max_runtime_s=60)
    again.start()
    again.stop()
