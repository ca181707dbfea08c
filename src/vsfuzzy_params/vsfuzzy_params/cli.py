"""
argparse types for the command-line tools (pure Python).

Every value checked before anything starts, one line naming the option and the valid range
(argparse prints it and exits with 2, no traceback).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

__all__ = ['number', 'host_port', 'new_path']


def number(
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_exclusive: bool = False,
    integer: bool = False,
):
    """Return a finite number in [lo, hi] ((lo, hi] with ``lo_exclusive``)."""
    left = '(' if lo_exclusive else '['
    text = f'{left}{"-inf" if lo is None else f"{lo:g}"}, {"inf" if hi is None else f"{hi:g}"}]'

    def parse(value: str):
        try:
            x = int(value) if integer else float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"'{value}' is not a {'whole ' if integer else ''}number (valid: {text})"
            ) from None
        if (
            not math.isfinite(x)
            or (lo is not None and (x < lo or (lo_exclusive and x == lo)))
            or (hi is not None and x > hi)
        ):
            raise argparse.ArgumentTypeError(f'{value} is outside the valid range {text}')
        return x

    return parse


def host_port(value: str) -> tuple[str, int]:
    host, sep, port = value.rpartition(':')
    if not sep or not host:
        raise argparse.ArgumentTypeError(f"'{value}' is not HOST:PORT (e.g. 127.0.0.1:9750)")
    try:
        p = int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"'{value}': port '{port}' is not a number in [1, 65535]"
        ) from None
    if not 1 <= p <= 65535:
        raise argparse.ArgumentTypeError(f"'{value}': port {p} is outside [1, 65535]")
    return host, p


def new_path(value: str) -> Path:
    """Return a directory to write into: it may exist as a directory, not as a file."""
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f'{value} exists and is not a directory')
    return path
