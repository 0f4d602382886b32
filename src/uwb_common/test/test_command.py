import errno
import signal

import pytest

from uwb_common.core.command import run_command
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.exit_codes import EXIT_INTERRUPTED, EXIT_USAGE


@pytest.fixture(autouse=True)
def _signal_handlers_restored():
    """run_command installs its stop handlers; pytest keeps its own."""
    previous = {number: signal.getsignal(number) for number in (signal.SIGINT, signal.SIGTERM)}
    yield
    for number, handler in previous.items():
        signal.signal(number, handler)


def _raise(error: BaseException):
    def work() -> int:
        raise error
    return work


def test_the_work_s_own_exit_status_is_returned():
    assert run_command("tool", lambda: 1) == 1


def test_a_usage_error_exits_2_with_its_message_in_one_line(capsys):
    assert run_command("tool", _raise(ConfigurationError("'x' must be > 0"))) == EXIT_USAGE
    assert capsys.readouterr().err == "tool: 'x' must be > 0\n"


def test_a_failed_write_names_the_output_when_the_error_names_no_file(capsys):
    status = run_command("tool", _raise(OSError(errno.ENOSPC, "No space left on device")), output="out/report.json")
    assert status == EXIT_USAGE
    assert capsys.readouterr().err == "tool: cannot write out/report.json: No space left on device\n"


def test_an_interruption_exits_130_saying_what_was_not_written(capsys):
    assert run_command("tool", _raise(KeyboardInterrupt()), interrupted="no report written") == EXIT_INTERRUPTED
    assert capsys.readouterr().err == "tool: interrupted; no report written\n"


def test_errors_other_than_the_usage_errors_are_not_hidden():
    with pytest.raises(ZeroDivisionError):
        run_command("tool", _raise(ZeroDivisionError()))
