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
