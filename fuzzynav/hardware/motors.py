"""The motor board: wheel speeds out, cumulative encoder ticks in, over a checksummed line protocol.

The protocol is specified in ``docs/motor-protocol.md``. In short, every frame is one ASCII line
``$BODY*CS\\n`` where BODY is comma-separated fields and CS the XOR of BODY's bytes as two hex
digits; the host sends one command and waits for exactly one reply. The framing functions
(:func:`encode_frame`, :func:`decode_frame`) are shared with the emulated board in
:mod:`fuzzynav.hardware.emulators`, so both ends speak the same bytes.

:class:`MotorBoard` takes any object with pyserial's ``read``/``write``/``reset_input_buffer``/
``close``; :meth:`MotorBoard.open` opens a real port with pyserial, imported only there.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

__all__ = [
    "DEFAULT_WATCHDOG_S",
    "FLAG_STOPPED",
    "FLAG_WATCHDOG",
    "MAX_LINE_BYTES",
    "MAX_SPEED_MM_S",
    "PROTOCOL_VERSION",
    "ChecksumError",
    "EncoderReading",
    "FrameError",
    "MotorBoard",
    "MotorBoardError",
    "MotorLinkError",
    "MotorReplyError",
    "MotorTimeout",
    "checksum",
    "decode_frame",
    "encode_frame",
]

PROTOCOL_VERSION = 1
MAX_LINE_BYTES = 64  # longest frame, '$' to '\n' included [bytes]
MAX_SPEED_MM_S = 10_000  # largest |speed| a SPD command may carry [mm/s]
DEFAULT_WATCHDOG_S = 0.3  # the board's watchdog after power-up [s]
FLAG_WATCHDOG = 1  # ENC flags bit: the watchdog stopped the motors since the last SPD
FLAG_STOPPED = 2  # ENC flags bit: the motors are stopped (STOP, watchdog or power-up)

_INT32 = 1 << 32


class MotorBoardError(Exception):
    """Anything that went wrong talking to the motor board."""


class MotorLinkError(MotorBoardError):
    """The serial link itself failed (port closed, device gone, write error)."""


class MotorTimeout(MotorBoardError):
    """No complete reply within the timeout."""


class FrameError(MotorBoardError):
    """A line that is not a frame: no ``$``, no ``*``, too long, not ASCII."""


class ChecksumError(FrameError):
    """A frame whose checksum does not match its body."""


class MotorReplyError(MotorBoardError):
    """The board answered ``ERR,<code>`` or something that does not answer the command."""

    def __init__(self, message: str, code: str | None = None) -> None:
        super().__init__(message)
        self.code = code


def checksum(body: bytes) -> int:
    """XOR of every byte of a frame's body (between ``$`` and ``*``)."""
    value = 0
    for byte in body:
        value ^= byte
    return value


def encode_frame(fields: Sequence[object]) -> bytes:
    """``["SPD", 120, -80]`` -> ``b"$SPD,120,-80*51\\n"``."""
    body = ",".join(str(f) for f in fields).encode("ascii")
    if b"$" in body or b"*" in body or b"\n" in body:
        raise FrameError(f"field contains a reserved character: {body!r}")
    frame = b"$" + body + b"*" + f"{checksum(body):02X}".encode("ascii") + b"\n"
    if len(frame) > MAX_LINE_BYTES:
        raise FrameError(f"frame longer than {MAX_LINE_BYTES} bytes: {frame!r}")
    return frame


def decode_frame(line: bytes) -> list[str]:
    """One received line (with or without its ``\\r\\n``) -> its fields.

    Raises:
        FrameError: not of the form ``$BODY*CS``.
        ChecksumError: CS does not match BODY.
    """
    line = line.rstrip(b"\r\n")
    if len(line) + 1 > MAX_LINE_BYTES:
        raise FrameError(f"line longer than {MAX_LINE_BYTES} bytes")
    if not line.startswith(b"$") or len(line) < 4 or line[-3:-2] != b"*":
        raise FrameError(f"not a frame: {line!r}")
    body, cs_text = line[1:-3], line[-2:]
    try:
        cs = int(cs_text.decode("ascii"), 16)
        text = body.decode("ascii")
    except (UnicodeDecodeError, ValueError) as err:
        raise FrameError(f"not a frame: {line!r}") from err
    if cs != checksum(body):
        raise ChecksumError(f"checksum {cs:02X} != {checksum(body):02X} in {line!r}")
    return text.split(",")


class SerialLike(Protocol):
    """The part of ``serial.Serial`` the board client uses."""

    def read(self, size: int = 1) -> bytes: ...
    def write(self, data: bytes) -> int | None: ...
    def reset_input_buffer(self) -> None: ...
    def close(self) -> None: ...


@dataclass(frozen=True)
class EncoderReading:
    """One ``ENC`` reply, ticks unwrapped from the board's int32 counters."""

    left: int  # cumulative ticks of the left wheel since the client opened (+ forward)
    right: int  # cumulative ticks of the right wheel
    board_time_s: float  # the board's own clock [s]
    flags: int  # FLAG_WATCHDOG | FLAG_STOPPED

    @property
    def watchdog_tripped(self) -> bool:
        return bool(self.flags & FLAG_WATCHDOG)

    @property
    def stopped(self) -> bool:
        return bool(self.flags & FLAG_STOPPED)


class MotorBoard:
    """Host side of the motor protocol: one command, one reply, retried on a garbled reply.

    Every command is idempotent (speeds are absolute, ticks cumulative), so a command whose reply
    timed out or failed its checksum is simply sent again, ``retries`` times.
    """

    def __init__(self, port: SerialLike, *, timeout_s: float = 0.25, retries: int = 1) -> None:
        self._port = port
        self.timeout_s = timeout_s  # wait for one reply [s]
        self.retries = retries
        self._last_raw: tuple[int, int] | None = None
        self._ticks = [0, 0]
        self._buffer = bytearray()

    @classmethod
    def open(cls, port: str, *, baudrate: int = 115200, timeout_s: float = 0.25,
             retries: int = 1) -> MotorBoard:
        """Open ``port`` with pyserial (the ``fuzzynav[hardware]`` extra)."""
        try:
            import serial
        except ImportError as err:  # pragma: no cover - depends on the environment
            raise ImportError("the motor board needs pyserial: pip install 'fuzzynav[hardware]'") \
                from err
        try:
            link = serial.Serial(port, baudrate, timeout=0.02, write_timeout=timeout_s)
        except (serial.SerialException, OSError) as err:
            raise MotorLinkError(f"cannot open motor board port {port}: {err}") from err
        return cls(link, timeout_s=timeout_s, retries=retries)

    def __enter__(self) -> MotorBoard:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- commands -------------------------------------------------------------------------------

    def ping(self) -> tuple[int, str]:
        """(protocol version, firmware name) of the board."""
        reply = self._command(["PING"], "PONG")
        if len(reply) != 3:
            raise MotorReplyError(f"malformed PONG reply: {reply}")
        return _int(reply[1], reply), reply[2]

    def set_speeds(self, v_left_mps: float, v_right_mps: float) -> tuple[float, float]:
        """Command both wheel speeds [m/s]; returns what the board applied (after its clamp)."""
        left, right = _mm_s(v_left_mps), _mm_s(v_right_mps)
        reply = self._command(["SPD", left, right], "ACK")
        if len(reply) != 4 or reply[1] != "SPD":
            raise MotorReplyError(f"SPD answered with {reply}")
        return _int(reply[2], reply) / 1000.0, _int(reply[3], reply) / 1000.0

    def stop(self) -> None:
        """Stop both wheels now."""
        reply = self._command(["STOP"], "ACK")
        if reply[1:] != ["STOP"]:
            raise MotorReplyError(f"STOP answered with {reply}")

    def set_watchdog(self, timeout_s: float) -> float:
        """Set the board's watchdog [s]; returns the value it accepted."""
        reply = self._command(["WDT", int(round(timeout_s * 1000))], "ACK")
        if len(reply) != 3 or reply[1] != "WDT":
            raise MotorReplyError(f"WDT answered with {reply}")
        return _int(reply[2], reply) / 1000.0

    def read_ticks(self) -> EncoderReading:
        """Cumulative encoder ticks, counted from the first reading of this client."""
        reply = self._command(["ENC"], "ENC")
        if len(reply) != 5:
            raise MotorReplyError(f"malformed ENC reply: {reply}")
        raw = (_int(reply[1], reply), _int(reply[2], reply))
        if self._last_raw is not None:
            for i in range(2):  # the board's counters are int32 and wrap
                delta = (raw[i] - self._last_raw[i]) % _INT32
                self._ticks[i] += delta - _INT32 if delta >= _INT32 // 2 else delta
        self._last_raw = raw
        return EncoderReading(self._ticks[0], self._ticks[1],
                              _int(reply[3], reply) / 1000.0, _int(reply[4], reply))

    def close(self) -> None:
        try:
            self._port.close()
        except Exception:  # noqa: BLE001 - closing a dead link must not mask the real error
            pass

    # -- transport ------------------------------------------------------------------------------

    def _command(self, fields: Sequence[object], expect: str) -> list[str]:
        frame = encode_frame(fields)
        last_error: MotorBoardError | None = None
        for _ in range(self.retries + 1):
            try:
                self._port.reset_input_buffer()  # drop a late reply to an earlier attempt
                self._buffer.clear()
                self._port.write(frame)
                reply = self._read_reply()
                while _stale(reply, str(fields[0]), expect):  # a late reply to an earlier one
                    reply = self._read_reply()
            except (MotorTimeout, FrameError) as err:
                last_error = err
                continue
            except MotorBoardError:
                raise
            except Exception as err:  # pyserial's SerialException, OSError
                raise MotorLinkError(f"motor board link failed: {err}") from err
            if reply[0] == "ERR":
                code = reply[1] if len(reply) > 1 else "?"
                if code == "CHECKSUM":  # our frame was garbled on the way: send it again
                    last_error = MotorReplyError("board reported a checksum error", code)
                    continue
                raise MotorReplyError(f"board rejected {fields[0]}: ERR,{code}", code)
            if reply[0] != expect:
                raise MotorReplyError(f"{fields[0]} answered with {reply}")
            return reply
        assert last_error is not None
        raise last_error

    def _read_reply(self) -> list[str]:
        """The next frame from the board, skipping blank lines and non-frame noise before ``$``."""
        deadline = time.monotonic() + self.timeout_s
        while True:
            newline = self._buffer.find(b"\n")
            if newline >= 0:
                line = bytes(self._buffer[: newline + 1])
                del self._buffer[: newline + 1]
                start = line.find(b"$")
                if start < 0:
                    continue  # noise or a blank line
                fields = decode_frame(line[start:])
                if fields[0] == "BOOT":  # the board restarted: its announcement is no reply
                    continue
                return fields
            if len(self._buffer) > 4 * MAX_LINE_BYTES:
                self._buffer.clear()
                raise FrameError("no line end in the board's output")
            if time.monotonic() >= deadline:
                raise MotorTimeout(f"no reply from the motor board within {self.timeout_s:.3f} s")
            chunk = self._port.read(1)  # blocks for at most the port's own (short) timeout
            if chunk:
                waiting = int(getattr(self._port, "in_waiting", 0) or 0)
                self._buffer.extend(chunk + (self._port.read(waiting) if waiting else b""))


def _stale(reply: list[str], command: str, expect: str) -> bool:
    """A reply that answers another command: a late reply to an earlier, timed-out attempt.

    Resetting the input buffer before sending drops replies that came in time to be dropped;
    one that arrives after that (a board or link slower than ``timeout_s``, as under load)
    would otherwise be taken as this command's reply ("WDT answered with ACK,STOP").
    """
    if reply[0] == "ERR":
        return False
    if reply[0] == "ACK" and expect == "ACK":
        return len(reply) < 2 or reply[1] != command
    return reply[0] != expect and reply[0] in ("ACK", "ENC", "PONG")


def _mm_s(v_mps: float) -> int:
    value = float(v_mps)
    if value != value or abs(value) == float("inf"):
        raise ValueError(f"wheel speed must be finite, got {v_mps!r}")
    mm_s = int(round(value * 1000.0))
    return max(-MAX_SPEED_MM_S, min(MAX_SPEED_MM_S, mm_s))


def _int(text: str, reply: list[str]) -> int:
    try:
        return int(text)
    except ValueError as err:
        raise MotorReplyError(f"non-integer field {text!r} in {reply}") from err
