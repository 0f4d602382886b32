"""Output files that are whole or absent: checked before the work, written under a temporary
name and renamed when complete, so a full disk or a crash never leaves half a file behind
that a re-run would mistake for a result."""

from __future__ import annotations

import contextlib
import os
import pathlib
import shutil
import tempfile
from collections.abc import Iterator

from uwb_common.core.errors import ConfigurationError


def check_writable(path: pathlib.Path, what: str) -> None:
    """ConfigurationError naming `what` and `path` unless a file can be created there (its
    directory is made when missing)."""
    path = pathlib.Path(path)
    if path.is_dir():
        raise ConfigurationError(f"{what} {path} is a directory")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.", suffix=".check"):
            pass
    except OSError as error:
        raise ConfigurationError(f"cannot write {what} {path}: {error.strerror or error}") from None


@contextlib.contextmanager
def written_atomically(path: pathlib.Path) -> Iterator[pathlib.Path]:
    """A temporary path beside `path` to write to; renamed onto `path` when the block ends
    without an exception, removed otherwise."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # The temporary ends in the file's own extension and no other ("-", not "."): writers that go
    # by the name (matplotlib) would take the random part of ".plot.x7k2q" for a format.
    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}-", suffix=path.suffix)
    os.close(descriptor)
    temporary = pathlib.Path(temporary)
    try:
        yield temporary
        temporary.replace(path)
    finally:
        temporary.unlink(missing_ok=True)


def write_text_atomically(path: pathlib.Path, text: str) -> None:
    with written_atomically(path) as temporary:
        temporary.write_text(text)


@contextlib.contextmanager
def directory_written_atomically(path: pathlib.Path) -> Iterator[pathlib.Path]:
    """A not-yet-existing temporary directory path beside `path` to create and fill; renamed
    onto `path` when the block ends without an exception, removed otherwise (a bag directory
    half written by a full disk must not block the re-run as "output exists")."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.parent / f".{path.name}.partial-{os.getpid()}"
    shutil.rmtree(temporary, ignore_errors=True)
    try:
        yield temporary
        temporary.rename(path)
    finally:
        shutil.rmtree(temporary, ignore_errors=True)


def remove_previous_recording(path: pathlib.Path) -> None:
    """Remove what an earlier run of the same job recorded at `path` (`record` refuses to
    write into an existing directory), so that a job runs again and again into its own
    output folder; anything else there is left alone."""
    if path.is_dir() and (path / "metadata.yaml").is_file():
        shutil.rmtree(path)
