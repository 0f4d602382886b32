"""The exit statuses of every program of the stack (0: it gave its result)."""

EXIT_FAILED = 1  # it ran but gave no result: a damaged recording, nothing recorded, a failed run
EXIT_USAGE = 2  # the user's mistake: arguments, files, parameters (argparse's status too)
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports Ctrl-C
