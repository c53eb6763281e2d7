"""The motor protocol: framing, round trips with the emulated board, errors, and its watchdog."""

from __future__ import annotations

import os
import time

import pytest

from fuzzynav.hardware.emulators import EmulatorClock, MotorBoardEmulator, SimulatedRobot
from fuzzynav.hardware.motors import (
    FLAG_STOPPED,
    FLAG_WATCHDOG,
    ChecksumError,
    FrameError,
    MotorBoard,
    MotorLinkError,
    MotorReplyError,
    MotorTimeout,
    checksum,
    decode_frame,
    encode_frame,
)
from fuzzynav.robot import RobotParams


def test_frame_round_trip_and_checksum() -> None:
    frame = encode_frame(["SPD", 120, -80])
    assert frame == b"$SPD,120,-80*51\n"
    assert checksum(b"SPD,120,-80") == 0x51
    assert decode_frame(frame) == ["SPD", "120", "-80"]
    assert decode_frame(frame.rstrip(b"\n") + b"\r\n") == ["SPD", "120", "-80"]
    assert decode_frame(b"$spd*" + f"{checksum(b'spd'):02x}".encode()) == ["spd"]


@pytest.mark.parametrize("line", [b"SPD,1,2*00\n", b"$SPD,1,2\n", b"$*\n", b"$A*ZZ\n",
                                  b"$" + b"A" * 70 + b"*00\n"])
def test_malformed_frames_are_refused(line: bytes) -> None:
    with pytest.raises(FrameError):
        decode_frame(line)


def test_bad_checksum_is_detected() -> None:
    with pytest.raises(ChecksumError):
        decode_frame(b"$SPD,120,-80*52\n")
    with pytest.raises(FrameError):
        encode_frame(["SPD", "1*2"])


@pytest.fixture
def board():
    clock = EmulatorClock(1.0)
    robot = SimulatedRobot(RobotParams(), clock=clock)
    with MotorBoardEmulator(robot, clock, tick_offset=(2**31 - 50, -(2**31) + 50)) as emu:
        host = MotorBoard.open(emu.port, timeout_s=0.3)
        yield emu, host
        host.close()


def test_round_trips(board) -> None:
    emu, host = board
    assert host.ping() == (1, emu.firmware)
    assert host.set_watchdog(1.0) == 1.0
    start = host.read_ticks()
    assert (start.left, start.right) == (0, 0) and start.stopped
    assert host.set_speeds(0.3, -0.3) == (0.3, -0.3)
    assert emu.robot.command == (0.3, -0.3)
    assert host.set_speeds(5.0, 0.1) == (0.6, 0.1)  # clamped to the robot's wheel limit
    time.sleep(0.25)
    moved = host.read_ticks()
    # The emulated counters start near the int32 limits and wrap; the host unwraps them.
    assert moved.left > 100 and moved.right > 5 and not moved.stopped
    host.stop()
    assert emu.robot.command == (0.0, 0.0)
    assert emu.stops[-1].reason == "STOP"
    assert host.read_ticks().flags & FLAG_STOPPED


def test_garbled_reply_is_retried(board) -> None:
    emu, host = board
    emu.corrupt_replies = 1
    assert host.set_speeds(0.1, 0.1) == (0.1, 0.1)
    emu.corrupt_replies = 2
    with pytest.raises(ChecksumError):
        host.set_speeds(0.1, 0.1)


def test_timeout_and_retry(board) -> None:
    emu, host = board
    emu.drop_replies = 1
    assert host.ping()[0] == 1
    emu.drop_replies = 2
    t0 = time.monotonic()
    with pytest.raises(MotorTimeout):
        host.read_ticks()
    assert time.monotonic() - t0 < 2.0


def _raw_exchange(port: str, line: bytes) -> list[str]:
    import serial

    with serial.Serial(port, 115200, timeout=1.0) as link:
        link.write(line)
        return decode_frame(link.readline())


@pytest.mark.parametrize(("line", "code"), [
    (b"$SPD,1,2*00\n", "CHECKSUM"),
    (encode_frame(["FLY"]), "UNKNOWN"),
    (encode_frame(["SPD", 1]), "ARGS"),
    (encode_frame(["SPD", "a", 2]), "ARGS"),
    (encode_frame(["SPD", 20000, 0]), "RANGE"),
    (encode_frame(["WDT", 0]), "RANGE"),
    (b"SPD,1,2\n", "FRAME"),
])
def test_board_errors(board, line: bytes, code: str) -> None:
    emu, _ = board
    assert _raw_exchange(emu.port, line) == ["ERR", code]
    assert emu.robot.command == (0.0, 0.0)  # nothing was executed


def test_board_error_raises_with_code(board) -> None:
    emu, host = board
    with pytest.raises(MotorReplyError) as info:
        host.set_watchdog(10.0)
    assert info.value.code == "RANGE"


def test_board_watchdog_stops_the_wheels(board) -> None:
    emu, host = board
    host.set_watchdog(0.1)
    host.set_speeds(0.2, 0.2)
    t0 = time.monotonic()
    deadline = t0 + 3.0
    while emu.robot.command != (0.0, 0.0) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert emu.robot.command == (0.0, 0.0)
    assert emu.stops[-1].reason == "watchdog"
    assert 0.08 <= emu.stops[-1].real_s - t0 < 1.0
    assert host.read_ticks().flags == FLAG_WATCHDOG | FLAG_STOPPED
    host.set_speeds(0.1, 0.1)  # a new SPD takes control back
    assert host.read_ticks().flags == 0


def test_closed_port_is_a_link_error(board) -> None:
    emu, host = board
    emu.close_port()
    with pytest.raises(MotorLinkError):
        host.read_ticks()


def test_board_with_its_port_closed_still_stops_the_wheels(board) -> None:
    """A pulled cable leaves the board powered: its own watchdog stops the wheels, as a real
    board's does (the emulated board used to stop running it with its port)."""
    emu, host = board
    host.set_watchdog(0.2)
    host.set_speeds(0.3, 0.3)
    assert emu.robot.command == (0.3, 0.3)
    t0 = time.monotonic()
    emu.close_port()
    deadline = t0 + 3.0
    while emu.robot.command != (0.0, 0.0) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert emu.robot.command == (0.0, 0.0)
    assert emu.stops[-1].reason == "watchdog" and emu.stops[-1].real_s - t0 < 1.0
    assert emu.flags == FLAG_WATCHDOG | FLAG_STOPPED


def test_open_missing_port() -> None:
    with pytest.raises(MotorLinkError):
        MotorBoard.open(os.path.join("/dev", "no-such-motor-board"))


def test_overlong_line_is_one_frame_error(board) -> None:
    import serial

    emu, host = board
    with serial.Serial(emu.port, 115200, timeout=1.0) as link:
        link.write(b"$SPD," + b"1" * 100 + b"*00\n")
        assert decode_frame(link.readline()) == ["ERR", "FRAME"]
        link.write(encode_frame(["PING"]))
        assert decode_frame(link.readline())[0] == "PONG"  # the board resynchronised


class _LateBoard:
    """A serial port whose board answers each command, but the reply to the first STOP comes
    only after the host has sent its next command (a board slower than the client's timeout,
    as on a loaded machine)."""

    def __init__(self) -> None:
        self.pending = bytearray()
        self.late = b""
        self.sent: list[list[str]] = []

    def write(self, data: bytes) -> int:
        fields = decode_frame(data)
        self.sent.append(fields)
        self.pending.extend(self.late)  # the late reply arrives now, before this one's
        self.late = b""
        reply = ["ACK", *fields] if fields[0] in ("STOP", "WDT") else ["PONG", 1, "x"]
        if fields[0] == "STOP" and len(self.sent) == 1:
            self.late = encode_frame(reply)  # missed its deadline: comes after the retry's
        self.pending.extend(encode_frame(reply))
        return len(data)

    def read(self, size: int = 1) -> bytes:
        out = bytes(self.pending[:size])
        del self.pending[:size]
        return out

    @property
    def in_waiting(self) -> int:
        return len(self.pending)

    def reset_input_buffer(self) -> None:
        self.pending.clear()

    def close(self) -> None:
        pass


def test_a_late_reply_to_an_earlier_command_is_not_taken_for_this_ones() -> None:
    """STOP, its reply late, then WDT: the late ACK,STOP is skipped, not reported as the WDT's
    reply ("WDT answered with ['ACK', 'STOP']" stopped a drive at start under load)."""
    port = _LateBoard()
    host = MotorBoard(port, timeout_s=0.05)
    host.stop()
    assert host.set_watchdog(0.3) == 0.3
    assert [f[0] for f in port.sent] == ["STOP", "WDT"]
