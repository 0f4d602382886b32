"""argparse argument types shared by the command-line tools."""

from __future__ import annotations

import argparse
import math
import pathlib


def path_argument(text: str) -> pathlib.Path:
    """A file or directory argument. An empty one (an unset shell variable) is refused: pathlib
    would read it as the current directory and the error would name '.'."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"empty path {text!r}")
    return pathlib.Path(text)


def topic_argument(text: str) -> str:
    """A topic name argument; an empty one is refused (no bag holds it, and a message listing it
    would show nothing)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"empty topic name {text!r}")
    return text


def bounded(low: float, high: float, unit: str):
    """argparse type: a number within [low, high] (NaN is not)."""
    def parse(text: str) -> float:
        value = float(text)  # a ValueError: argparse names the option and the text
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be within {low:g}..{high:g} {unit}, got {text!r}")
        return value
    return parse


def finite_number(text: str) -> float:
    """argparse type: a finite number."""
    value = float(text)  # a ValueError: argparse names the option and the text
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def positive_number(text: str) -> float:
    """argparse type: a finite number > 0."""
    value = finite_number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def positive_duration(text: str) -> float:
    """argparse type: a duration > 0 s; inf means without end."""
    value = float(text)
    if not value > 0:  # NaN too
        raise argparse.ArgumentTypeError(f"must be > 0 s, got {text!r}")
    return value


def positive_integer(text: str) -> int:
    """argparse type: a whole number ≥ 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number ≥ 1, got {text!r}")
    return value
