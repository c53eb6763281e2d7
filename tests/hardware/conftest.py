"""Fixtures of emulated hardware. Every device lives in a fixture that closes it, and a final
check fails a test that leaks an emulator thread, so the suite leaves no pty or thread behind."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator

import pytest
from hardware_rig import Rig, close_rig, make_rig


@pytest.fixture
def rig() -> Iterator[Rig]:
    r = make_rig()
    yield r
    close_rig(r)


def _open_ptys() -> set[str]:
    """The pseudo-terminal ends this process holds open."""
    ends = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if target.startswith(("/dev/pts/", "/dev/ptmx")):
            ends.add(f"{fd}:{target}")
    return ends


@pytest.fixture(autouse=True)
def _no_leaked_threads_or_ptys() -> Iterator[None]:
    before = set(threading.enumerate())
    ptys_before = _open_ptys()
    yield
    deadline = time.monotonic() + 3.0
    while True:
        leaked = [t for t in threading.enumerate() if t not in before and t.is_alive()
                  and t.name in ("rplidar-a2-emulator", "motor-board-emulator", "lidar-reader")]
        if not leaked or time.monotonic() > deadline:
            break
        time.sleep(0.02)
    assert not leaked, f"threads left running: {leaked}"
    assert _open_ptys() <= ptys_before, f"ptys left open: {_open_ptys() - ptys_before}"
