"""argparse argument types shared by the command-line tools."""

from __future__ import annotations

import argparse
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
