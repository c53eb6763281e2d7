"""Progress of a long phase on stderr, on a terminal and off it.

On a terminal it is a tqdm bar. Off a terminal (a pipe, a file, ``nohup``) it is a plain line
when the phase starts, every ``every_s`` seconds while it runs and when it ends::

    warehouse: 241/1501 trials (16%), generation 12, best 1.307, mean 1.92, elapsed 1m12s, ETA 6m20s

so a log shows a run's state and pace without control characters. ``enabled=False`` prints
nothing. A phase without a count (one batched evaluation) is a :func:`phase`: a line when it
starts and one with its duration when it ends, on a terminal too.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import IO, Any

__all__ = ["Progress", "format_duration", "phase"]

EVERY_S = 30.0  # [s] between plain lines off a terminal; FUZZYNAV_PROGRESS_S overrides it


def format_duration(seconds: float) -> str:
    """``45s``, ``6m20s``, ``2h05m``."""
    seconds = max(0.0, float(seconds))
    if seconds < 60:
        return f"{seconds:.0f}s"
    minutes, secs = divmod(int(round(seconds)), 60)
    if minutes < 60:
        return f"{minutes}m{secs:02d}s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m"


class Progress:
    """``done`` of ``total`` units of one phase; see the module docstring.

    ``initial`` units were done before this process began (a resumed run): the rate and the ETA
    are this process's own. The pace is measured from the first update on: the first units carry
    the one-off costs (imports, compiling the kernels, a start controller evaluated alone), and an
    ETA from them alone would read hours for a ten-minute run, so there is none until a second
    update has come in.
    """

    def __init__(self, total: int, desc: str, unit: str = "it", *, initial: int = 0,
                 enabled: bool | None = None, every_s: float | None = None,
                 stream: IO[str] | None = None) -> None:
        self.total, self.desc, self.unit = int(total), desc, unit
        self.done = self._initial = int(initial)
        self.every_s = _every_s() if every_s is None else every_s
        self.stream = stream if stream is not None else sys.stderr
        self.fields: dict[str, Any] = {}
        self._started = self._last_line = time.monotonic()
        self._pace_from: tuple[float, int] | None = None  # (time, done) at the first update
        self._bar = None
        self._plain = False
        if enabled is False:
            return
        if _is_terminal(self.stream):
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, initial=self.done, desc=desc, unit=unit,
                             dynamic_ncols=True, file=self.stream)
        else:
            self._plain = True
            self._line()

    def update(self, done: int, **fields: Any) -> None:
        """``done`` units in all (not an increment); ``fields`` are shown after the count."""
        self.fields.update({k: v for k, v in fields.items() if v is not None})
        step, self.done = int(done) - self.done, int(done)
        if self._pace_from is None and self.done > self._initial:
            self._pace_from = (time.monotonic(), self.done)
        if self._bar is not None:
            if self.fields:
                self._bar.set_postfix({k: _show(v) for k, v in self.fields.items()},
                                      refresh=False)
            self._bar.update(step)
        elif self._plain and time.monotonic() - self._last_line >= self.every_s:
            self._line()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self._plain:
            self._line(final=True)
            self._plain = False

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def line(self) -> str:
        """The plain line for the current state."""
        elapsed = time.monotonic() - self._started
        parts = [f"{self.done}/{self.total} {self.unit}"
                 + (f" ({100 * self.done / self.total:.0f}%)" if self.total else "")]
        parts += [f"{k} {_show(v)}" for k, v in self.fields.items()]
        parts.append(f"elapsed {format_duration(elapsed)}")
        if self._pace_from is not None and self._pace_from[1] < self.done < self.total:
            since, from_done = self._pace_from
            pace = (time.monotonic() - since) / (self.done - from_done)  # [s] per unit
            parts.append(f"ETA {format_duration(pace * (self.total - self.done))}")
        return f"{self.desc}: " + ", ".join(parts)

    def _line(self, final: bool = False) -> None:
        print(self.line() + (" (done)" if final and self.done >= self.total else ""),
              file=self.stream, flush=True)
        self._last_line = time.monotonic()


@contextmanager
def phase(desc: str, *, enabled: bool | None = None,
          stream: IO[str] | None = None) -> Iterator[None]:
    """``desc ...`` when a phase without a count starts, ``desc: done in 45s`` when it ends."""
    stream = stream if stream is not None else sys.stderr
    if enabled is False:
        yield
        return
    started = time.monotonic()
    print(f"{desc} ...", file=stream, flush=True)
    yield
    print(f"{desc}: done in {format_duration(time.monotonic() - started)}", file=stream,
          flush=True)


def _every_s() -> float:
    try:
        return max(0.0, float(os.environ.get("FUZZYNAV_PROGRESS_S", EVERY_S)))
    except ValueError:
        return EVERY_S


def _is_terminal(stream: IO[str]) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def _show(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)
