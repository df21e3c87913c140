"""The virtual Due launcher and the DAC tap listener, without the firmware."""

import socket
import stat

import pytest

from host.rig.dac_tap import DacTap, parse_latch
from host.rig.virtual_due import (
    BINARY_ENV,
    BUILD_COMMAND,
    VirtualDue,
    VirtualDueError,
    VirtualDueNotBuilt,
    find_binary,
)


def script(tmp_path, body):
    path = tmp_path / "fake_due"
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


def test_missing_binary_names_the_build_command(tmp_path, monkeypatch):
    monkeypatch.setenv(BINARY_ENV, str(tmp_path / "nothing"))
    with pytest.raises(VirtualDueNotBuilt) as caught:
        find_binary()
    assert BUILD_COMMAND in str(caught.value) and BINARY_ENV in str(caught.value)


def test_env_variable_selects_the_binary(tmp_path, monkeypatch):
    fake = script(tmp_path, "exit 0\n")
    monkeypatch.setenv(BINARY_ENV, str(fake))
    assert find_binary() == fake


def test_launcher_reads_the_pty_line_and_passes_flags(tmp_path):
    args_file = tmp_path / "args"
    fake = script(tmp_path, f"trap 'exit 0' TERM\necho \"$@\" > {args_file}\necho starting\n"
                            'echo "pty /dev/pts/99"\nwhile true; do sleep 0.05; done\n')
    due = VirtualDue(binary=fake, dac_udp_port=4321, time_scale=20, store=tmp_path / "s",
                     max_runtime_s=5)
    assert due.start() == "/dev/pts/99"
    assert due.returncode is None
    assert due.stop() == 0
    args = args_file.read_text().split()
    assert args[args.index("--dac-udp") + 1] == "4321"
    assert args[args.index("--time-scale") + 1] == "20"
    assert args[args.index("--max-runtime-s") + 1] == "5"
    assert args[args.index("--store") + 1] == str(tmp_path / "s")


def test_launcher_reports_a_process_that_dies(tmp_path):
    fake = script(tmp_path, 'echo "cannot open pty" >&2\nexit 3\n')
    with pytest.raises(VirtualDueError, match=r"exited with code 3(.|\n)*cannot open pty"):
        VirtualDue(binary=fake).start()


def test_launcher_times_out_without_a_pty_line(tmp_path):
    fake = script(tmp_path, "sleep 5\n")
    with pytest.raises(VirtualDueError, match="printed no 'pty <path>' line"):
        VirtualDue(binary=fake, start_timeout_s=0.3).start()


def test_parse_latch():
    latch = parse_latch(b"latch 1234 10 20 30 0 0 0 0 255\n", 1.5)
    assert latch.board_ms == 1234 and latch.codes == (10, 20, 30, 0, 0, 0, 0, 255)
    for bad in (b"latch 1 2 3\n", b"latch x 0 0 0 0 0 0 0 0\n", b"latch 1 0 0 0 0 0 0 0 256\n",
                b"lurch 1 0 0 0 0 0 0 0 0\n", b"\xff\xfe"):
        with pytest.raises(ValueError, match="DAC tap datagram"):
            parse_latch(bad)


def test_tap_records_latches_and_keeps_malformed_datagrams():
    with DacTap() as tap, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        sender.sendto(b"latch 5 1 2 3 0 0 0 0 0\n", ("127.0.0.1", tap.port))
        sender.sendto(b"garbage\n", ("127.0.0.1", tap.port))
        sender.sendto(b"latch 9 4 5 6 0 0 0 0 0\n", ("127.0.0.1", tap.port))
        latch = tap.wait_for(lambda l: l.board_ms == 9, timeout=2.0)
        assert latch.codes[:3] == (4, 5, 6)
        assert [l.board_ms for l in tap.latches()] == [5, 9]
        assert len(tap.errors) == 1 and "garbage" in tap.errors[0]
        with pytest.raises(TimeoutError, match="no matching DAC latch"):
            tap.wait_for(lambda l: l.board_ms == 99, timeout=0.1)
