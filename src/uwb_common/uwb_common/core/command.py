"""How a command-line program's work ends: its result, or one line that says why not.

Every batch command (replay, uwb-evaluate, placement, the system evaluation) runs its work
through `run_command`, so that each reports a user's mistake, a disk that fails and an
interruption alike: no traceback, the exit statuses of `exit_codes`, and an output that is
whole or absent (each command writes its files atomically).
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from uwb_common.core.errors import ConfigurationError
from uwb_common.core.exit_codes import EXIT_INTERRUPTED, EXIT_USAGE
from uwb_common.core.signals import stop_on_first_signal


def run_command(prog: str, work: Callable[[], int], *,
                usage_errors: tuple[type[Exception], ...] = (ConfigurationError,),
                output: object = None, interrupted: str = "nothing written") -> int:
    """`work()`'s exit status. SIGINT and SIGTERM interrupt it once (later ones are ignored
    while it cleans up); `usage_errors` and OSError (on writing `output`, when the error
    names no file) exit EXIT_USAGE with their message; an interruption EXIT_INTERRUPTED,
    saying `interrupted`."""
    stop_on_first_signal()
    try:
        return work()
    except usage_errors as error:
        print(f"{prog}: {error}", file=sys.stderr)
    except OSError as error:  # the disk filled up or went away during the work
        print(f"{prog}: cannot write {error.filename or output}: {error.strerror}", file=sys.stderr)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; {interrupted}", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_USAGE
