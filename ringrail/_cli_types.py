"""Argparse ``type=`` helpers shared by every ``ringrail`` subcommand.

argparse prefixes their messages with the option (``argument --seed: expected a
non-negative integer, got '-1'``) and exits with status 2 before any work starts, so a
bad number or an unusable path is refused in milliseconds, not after minutes of
collection. The path checks look at the file system as it is when the command starts
(a path can still go bad later; the writers report that too, naming the path).

Only the standard library is imported here: command modules import this at parser-build
time, which must stay fast (``ringrail --help``).
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from pathlib import Path

__all__ = [
    "positive_int",
    "nonnegative_int",
    "int_range",
    "float_range",
    "existing_file",
    "output_file",
    "output_file_with_suffix",
    "output_dir",
]


def _parse_int(text: str) -> int | None:
    try:
        return int(text)
    except ValueError:
        return None


def positive_int(text: str) -> int:
    """An integer >= 1."""
    value = _parse_int(text)
    if value is None or value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def nonnegative_int(text: str) -> int:
    """An integer >= 0 (seeds, counts that may be zero)."""
    value = _parse_int(text)
    if value is None or value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return value


def int_range(low: int, high: int) -> Callable[[str], int]:
    """An argparse type: an integer in ``[low, high]``."""

    def parse(text: str) -> int:
        value = _parse_int(text)
        if value is None or not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"expected an integer in [{low}, {high}], got {text!r}"
            )
        return value

    parse.__name__ = f"int_range({low}, {high})"
    return parse


def float_range(low: float, high: float, *, low_inclusive: bool = True) -> Callable[[str], float]:
    """An argparse type: a finite number in ``[low, high]`` (or ``(low, high]``).

    An upper bound is part of the point: ``--seconds 1e9`` must be refused at once, not
    after trying to allocate the frames of 31 years of video.
    """
    left = "[" if low_inclusive else "("

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        above_low = value >= low if low_inclusive else value > low
        if not (math.isfinite(value) and above_low and value <= high):
            raise argparse.ArgumentTypeError(
                f"expected a number in {left}{low:g}, {high:g}], got {text!r}"
            )
        return value

    parse.__name__ = f"float_range({low}, {high})"
    return parse


def existing_file(text: str) -> str:
    """A path to an existing regular file (not a directory); returned unchanged."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a directory, not a file")
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text!r} does not exist")
    if not os.access(path, os.R_OK):
        raise argparse.ArgumentTypeError(f"{text!r} is not readable")
    return text


def _check_writable_ancestor(path: Path, text: str) -> None:
    """The nearest existing ancestor must be a writable directory (parents get created)."""
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise argparse.ArgumentTypeError(f"cannot write {text!r}: {str(ancestor)!r} is a file")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(
            f"cannot write {text!r}: directory {str(ancestor)!r} is not writable"
        )


def output_file(text: str) -> str:
    """A file path that can be written: not a directory, under a writable directory."""
    if not text:
        raise argparse.ArgumentTypeError("expected a file path, got ''")
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a directory, expected a file")
    _check_writable_ancestor(path, text)
    return text


def output_file_with_suffix(*suffixes: str) -> Callable[[str], str]:
    """An argparse type: as :func:`output_file`, ending in one of ``suffixes`` (any case)."""
    wanted = tuple(s.lower() for s in suffixes)

    def parse(text: str) -> str:
        if not text.lower().endswith(wanted):
            raise argparse.ArgumentTypeError(
                f"expected a {' or '.join(suffixes)} file, got {text!r}"
            )
        return output_file(text)

    parse.__name__ = "output_file_with_suffix"
    return parse


def output_dir(text: str) -> str:
    """A directory path that exists or can be created, and is writable."""
    if not text:
        raise argparse.ArgumentTypeError("expected a directory path, got ''")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a file, expected a directory")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(f"directory {text!r} is not writable")
    else:
        _check_writable_ancestor(path, text)
    return text
