"""Argument types shared by the command-line tools (``fuzzynav drive``, ``fuzzynav replay``):
points and poses as ``X,Y`` and ``X,Y,THETA``, finite or refused."""

from __future__ import annotations

import argparse
import math

__all__ = ["point", "pose"]


def point(text: str) -> tuple[float, float]:
    """``X,Y`` [m] as a finite point."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"non-finite point {text!r}")
    return x, y


def pose(text: str) -> tuple[float, float, float]:
    """``X,Y,THETA`` [m, m, rad] as a finite pose."""
    try:
        x, y, theta = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y,THETA (m, m, rad), got {text!r}") from None
    if not all(math.isfinite(v) for v in (x, y, theta)):
        raise argparse.ArgumentTypeError(f"non-finite pose {text!r}")
    return x, y, theta
