"""Fuzzing a command-line entry point in-process: the project's contract for user errors and
hypothesis strategies for malformed arguments.

The contract: status 0 (done), 1 (no result) or 2 (bad input, the last stderr line starts with
the program's name and names the problem); never an uncaught exception or a traceback.
"""

from __future__ import annotations

import contextlib
import io
import pathlib
import signal
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass

from hypothesis import strategies as st

EXIT_STATUSES = (0, 1, 2)


@dataclass(frozen=True)
class CliOutcome:
    status: object  # what main returned or SystemExit carried (None counts as 0)
    stdout: str
    stderr: str

    @property
    def last_error_line(self) -> str:
        lines = self.stderr.rstrip("\n").split("\n")  # not splitlines(): it also breaks at \x1c-\x1e, \x85
        return lines[-1] if lines else ""


# Handlers a main() installs for its own process (stop on SIGINT/SIGTERM, replug on SIGUSR1).
_SIGNALS_A_MAIN_TAKES = (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1)


def run_main(main: Callable[[list[str]], int | None], argv: Sequence[str]) -> CliOutcome:
    """`main(argv)` with stdout and stderr captured and pytest's signal handlers given back after
    it; any exception other than SystemExit propagates, so the fuzz test fails on it with the
    arguments that raised it."""
    stdout, stderr = io.StringIO(), io.StringIO()
    kept = {number: signal.getsignal(number) for number in _SIGNALS_A_MAIN_TAKES}
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        try:
            status = main(list(argv))
        except SystemExit as exit_:
            status = exit_.code
        finally:
            for number, handler in kept.items():
                signal.signal(number, handler)
    return CliOutcome(0 if status is None else status, stdout.getvalue(), stderr.getvalue())


def assert_follows_the_error_contract(outcome: CliOutcome, prog: str, culprits: Iterable[object] = ()) -> None:
    """Status 0, 1 or 2 and no traceback; on 2 the last stderr line starts with `prog` and, when
    `culprits` are given (the option and value made wrong), names one of them."""
    assert outcome.status in EXIT_STATUSES, f"exit status {outcome.status!r}; stderr:\n{outcome.stderr}"
    assert "Traceback (most recent call last)" not in outcome.stderr, outcome.stderr
    if outcome.status != 2:
        return
    line = outcome.last_error_line
    assert line.startswith(prog) and len(line) > len(prog) + 2, f"no message naming the problem:\n{outcome.stderr}"
    names = [name for culprit in culprits for name in _spellings(culprit)]
    assert not names or any(name in line for name in names), f"the message names none of {names!r}:\n{outcome.stderr}"


def _spellings(culprit: object) -> list[str]:
    """How a message may name an option or a value: as given, without its dashes, as the Python
    name or in the singular ("anchor file" for --anchors), repr'd (argparse quotes odd values),
    a path also by its file name."""
    text = str(culprit)
    if text.startswith("<") and text.endswith(">"):  # a positional argument, named by its metavar
        text = text[1:-1]
    spellings = [text, repr(text)[1:-1]]
    if text.startswith("--"):
        spellings += [text[2:], text[2:].replace("-", "_"), text[2:].removesuffix("s")]
    if isinstance(culprit, pathlib.Path):
        spellings.append(culprit.name)
    return [spelling for spelling in spellings if spelling.strip()]


# Numbers as a shell passes them; the ones that break parsers and range checks come first.
SPECIAL_NUMBERS = ("nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e309", "-1e309", "1e308", "-1e308", "5e-324",
                   "1e-300", "0", "-0", "0.0", "-1", "-0.5", "1e-9", "1e9", "1e18", "9" * 40, "-" + "9" * 40, "0x10",
                   "1_000", "1e", ".", "", " ", "١٢", "½", "1,5", "+1", "true")

# What argv can hold: any text but NUL (the kernel ends an argument there) and lone surrogates;
# no line breaks either, which a message naming the argument would carry onto a second line.
garbage_texts = st.text(st.characters(exclude_characters="\x00\n\r", exclude_categories=("Cs",)), max_size=24)


def number_texts() -> st.SearchStrategy[str]:
    """Numeric-looking arguments: special values, any float (NaN, ±inf, subnormal), huge integers."""
    return st.one_of(st.sampled_from(SPECIAL_NUMBERS), st.floats().map(repr), st.integers(-(2 ** 70), 2 ** 70).map(str))


def short_duration_texts(limit_s: float = 0.1) -> st.SearchStrategy[str]:
    """`number_texts()` but a duration longer than `limit_s` (a valid real-time wait or run that would
    make an example slow)."""
    def short_or_invalid(text: str) -> bool:
        try:
            return not float(text) > limit_s
        except ValueError:
            return True

    return number_texts().filter(short_or_invalid)


class OutputPath:
    """An output argument, resolved against each example's own directory (see
    `output_directory`), so that no example sees what an earlier one wrote."""

    def __init__(self, relative: str) -> None:
        self.relative = relative

    def resolve(self, outputs: pathlib.Path, inputs: pathlib.Path | None) -> str:
        return str(outputs / self.relative)

    def __repr__(self) -> str:
        return f"OutputPath({self.relative!r})"


class InputPath:
    """An input argument: a file of the test's (module-scoped) inputs directory, by name."""

    def __init__(self, name: str) -> None:
        self.name = name

    def resolve(self, outputs: pathlib.Path, inputs: pathlib.Path | None) -> str:
        assert inputs is not None, "an InputPath needs the inputs directory"
        return str(inputs / self.name)

    def __repr__(self) -> str:
        return f"InputPath({self.name!r})"


BLOCKER = "blocker"  # a regular file in every example's directory


def output_paths(name: str) -> st.SearchStrategy[OutputPath]:
    """Where an output may be asked for: new, in folders to create, an existing directory, under
    a regular file, over an existing file, with an odd name."""
    return st.sampled_from([OutputPath(name), OutputPath(f"new/folders/{name}"), OutputPath(""),
                            OutputPath(f"{BLOCKER}/{name}"), OutputPath(BLOCKER), OutputPath(f"ünï cødé {name}")])


@contextlib.contextmanager
def output_directory() -> Iterator[pathlib.Path]:
    """A fresh directory holding only the regular file `BLOCKER`."""
    with tempfile.TemporaryDirectory(prefix="cli_fuzz_") as directory:
        path = pathlib.Path(directory)
        (path / BLOCKER).write_text("a file, not a directory")
        yield path


def resolve_arguments(arguments: Sequence[object], outputs: pathlib.Path,
                      inputs: pathlib.Path | None = None) -> list[str]:
    """The argv: OutputPath and InputPath placeholders resolved, everything else as text."""
    return [_resolve(argument, outputs, inputs) for argument in arguments]


def resolve_culprit(value: object, outputs: pathlib.Path, inputs: pathlib.Path | None = None) -> object:
    return pathlib.Path(_resolve(value, outputs, inputs)) if isinstance(value, (OutputPath, InputPath)) else value


def _resolve(argument: object, outputs: pathlib.Path, inputs: pathlib.Path | None) -> str:
    return argument.resolve(outputs, inputs) if isinstance(argument, (OutputPath, InputPath)) else str(argument)


DIRECTORY = object()  # see files_in


def files_in(directory: pathlib.Path, files: dict[str, object]) -> pathlib.Path:
    """Write `files` (name: text, bytes, DIRECTORY for a folder, None for absent) into `directory`."""
    for name, content in files.items():
        if content is DIRECTORY:
            (directory / name).mkdir()
        elif isinstance(content, bytes):
            (directory / name).write_bytes(content)
        elif content is not None:
            (directory / name).write_text(content)
    return directory


# Inputs wrong in the ways a user gets them wrong; every fuzz test's inputs directory has them.
BROKEN_INPUTS: dict[str, object] = {
    "missing.yaml": None,
    "folder": DIRECTORY,
    "binary.yaml": b"\x89PNG\r\n\x1a\n\xff\xfe\x00\x00",
    "broken.yaml": "key: [1, 2\n",
    "empty.yaml": "",
    "list.yaml": "- 1\n- 2\n",
    "tabs.yaml": "a:\n\tb: 1\n",
}


def input_paths(names: Iterable[str]) -> st.SearchStrategy[object]:
    """An input argument: one of `names` (files of the test's inputs), a broken input, or text."""
    return st.one_of(st.sampled_from(sorted({*names, *BROKEN_INPUTS})).map(InputPath), garbage_texts)


@st.composite
def one_mutation(draw, valid: dict[str, object], optional: dict[str, st.SearchStrategy],
                 bad: dict[str, st.SearchStrategy], flags: Sequence[str] = (),
                 required: Iterable[str] | None = None) -> tuple[list[object], list[object]]:
    """(arguments, culprits): the `valid` options, some `optional` ones with valid values and
    `flags`, then exactly one thing made wrong (a bad value for an option of `bad`, a required
    option left out, its value left out, an unknown option, a stray positional), which the
    culprits name. `valid` maps option to value; a value of None is a flag; a key "<NAME>" is
    a positional argument (its value alone, named NAME in argparse's messages). Only `required`
    options (default: all of `valid`) are left out: the others keep a valid run short."""
    options: dict[str, object] = dict(valid)
    for option in draw(st.lists(st.sampled_from(sorted(optional)), unique=True)) if optional else []:
        options[option] = draw(optional[option])
    for flag in draw(st.lists(st.sampled_from(list(flags)), unique=True)) if flags else []:
        options[flag] = None
    required = sorted(valid if required is None else required)
    kind = draw(st.sampled_from(("bad value", "bad value", "bad value", *(("left out",) if required else ()),
                                 "no value", "unknown option", "stray positional")))
    culprits: list[object] = []
    if kind == "bad value":
        option = draw(st.sampled_from(sorted(bad)))
        options[option] = value = draw(bad[option])
        culprits = [option, value]
    elif kind == "left out":
        option = draw(st.sampled_from(required))
        del options[option]
        culprits = [option]
    # Positionals first, as usage shows them: after an option of nargs="+" (--topics) argparse
    # would take them for its values.
    groups = [[options[option]] for option in sorted(options) if _positional(option)]
    groups += [[option] if options[option] is None else [option, options[option]]
               for option in draw(st.permutations(sorted(o for o in options if not _positional(o))))]
    if kind == "no value":
        option = draw(st.sampled_from(sorted(option for option in bad if not _positional(option))))
        groups.append([option])
        culprits = [option]
    elif kind == "unknown option":
        # Prefixed: argparse takes an unambiguous abbreviation of a real option for that option.
        option = "--bogus-" + draw(st.from_regex(r"[a-z0-9][a-z0-9-]{0,12}", fullmatch=True))
        groups.insert(draw(st.integers(0, len(groups))), [option])
        culprits = [option]
    elif kind == "stray positional":
        stray = draw(garbage_texts.filter(lambda text: text.strip() and not text.startswith("-")))
        groups.append([stray])
        culprits = [stray]
    return [argument for group in groups for argument in group], culprits


def _positional(option: str) -> bool:
    return option.startswith("<")
