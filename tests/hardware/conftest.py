"""Fixtures of emulated hardware. Every device lives in a fixture that closes it, and a final
check fails a test that leaks an emulator thread, so the suite leaves no pty or thread behind."""

from __future__ import annotations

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


@pytest.fixture(autouse=True)
def _no_leaked_threads() -> Iterator[None]:
    before = set(threading.enumerate())
    yield
    deadline = time.monotonic() + 3.0
    while True:
        leaked = [t for t in threading.enumerate() if t not in before and t.is_alive()
                  and t.name in ("rplidar-a2-emulator", "motor-board-emulator", "lidar-reader")]
        if not leaked or time.monotonic() > deadline:
            break
        time.sleep(0.02)
    assert not leaked, f"threads left running: {leaked}"
