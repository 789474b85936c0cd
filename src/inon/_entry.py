"""The `inon` console script: imports the command line inside the handler that makes Ctrl-C,
at any moment (even while Python is still importing), end with one line and exit status 130.

Kept free of imports beyond the standard library so that the window before the handler is as
short as Python's own start-up.
"""

from __future__ import annotations

import sys

# INTERRUPTED_EXIT: 128 + SIGINT, what shells report for a Ctrl-C
from inon._workers import INTERRUPTED_EXIT, say_interrupted


def main() -> None:
    try:
        from inon.cli import app

        app()  # says "interrupted" itself for a Ctrl-C while a command runs
    except KeyboardInterrupt:  # while importing, before the app could catch it
        say_interrupted()
        sys.exit(INTERRUPTED_EXIT)


if __name__ == "__main__":
    main()
