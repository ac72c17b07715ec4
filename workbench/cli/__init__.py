"""The ``workbench`` command.

Every command has ``--help``; those that report have ``--json`` (the same object on stdout,
nothing else there). A mistake of the user's (a :class:`~workbench.errors.WorkbenchError`
or a missing file) goes to stderr as ``workbench: error: ...`` with exit code 2; any other
exception is a bug and keeps its traceback (exit code 1); exit code 0 means success.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
from typing import NoReturn, Sequence

from workbench import __version__
from workbench.cli import campaign, diagnosis, model, plant, run
from workbench.cli.common import use_help_formatter
from workbench.errors import WorkbenchError

__all__ = ["EXIT_USAGE", "build_parser", "main", "console_main"]

#: Exit code of a user's mistake (as argparse's).
EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command (each module of this package adds its own)."""
    parser = argparse.ArgumentParser(
        prog="workbench", description="Learning-based, fault-tolerant control of the ACUREX solar field."
    )
    parser.add_argument("--version", action="version", version=f"workbench {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in (run, plant, model, diagnosis, campaign):
        module.register(sub)
    use_help_formatter(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = int(args.func(args))
        sys.stdout.flush()  # inside the try: a reader that has gone away is met here
        return code
    except (WorkbenchError, FileNotFoundError) as exc:
        print(f"workbench: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("workbench: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout (``| head``, say) closed it: stop quietly, as command-line tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


def console_main() -> NoReturn:
    """The ``workbench`` program: :func:`main` on ``sys.argv``, then exit with its code.

    Before the interpreter exits, the objects still alive (the imported libraries' modules,
    torch's tens of thousands among them) are frozen out of the garbage collector: the
    interpreter's last collection then does not walk them, a few tenths of a second of every
    command. Exit handlers still run and the standard streams are still flushed.
    """
    try:
        sys.exit(main())
    finally:  # also after argparse's own exit (--help, a usage error)
        gc.freeze()
