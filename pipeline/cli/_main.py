"""Entry point of the ``gearpipe`` command."""
from __future__ import annotations

import argparse
import importlib
import sys

from .._validation import GearpipeError, ParameterError
from ._output import add_verbosity_args, close_progress_bars, command_output

# One module per sub-command; each defines ``add_parser(subparsers)``.
_COMMANDS = (
    "gearpipe.cli._simulate",
    "gearpipe.cli._run",
    "gearpipe.cli._import",
    "gearpipe.cli._features",
    "gearpipe.cli._learn",
    "gearpipe.cli._gap",
    "gearpipe.cli._design",
)


def build_parser():
    parser = argparse.ArgumentParser(
        prog="gearpipe",
        description="Gearbox fault-severity recognition under variable speed and load.",
    )
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"gearpipe {__version__}")
    add_verbosity_args(parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in _COMMANDS:
        importlib.import_module(name).add_parser(sub)
    _add_verbosity_everywhere(sub)
    return parser


# Exit statuses: 0 success, 1 bad data or environment (a file, a store, a disk),
# 2 bad usage (argparse's own, an option value, an output that exists), 130 Ctrl-C.
EXIT_DATA, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130


def _exit_status(err):
    return EXIT_USAGE if isinstance(err, (ParameterError, FileExistsError)) else EXIT_DATA


def _one_line(err):
    text = " ".join(str(err).split())
    if isinstance(err, OSError) and not isinstance(err, GearpipeError) and err.filename is not None:
        if str(err.filename) not in text:
            text = f"{err.filename}: {text}"
    return text or type(err).__name__


def _add_verbosity_everywhere(subparsers_action):
    """-q / -v after the sub-command too (``gearpipe train ... -q``), at every level."""
    for p in subparsers_action.choices.values():
        add_verbosity_args(p, suppress=True)
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                _add_verbosity_everywhere(action)


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.verbosity < 0 and hasattr(args, "no_progress"):
        args.no_progress = True
    try:
        with command_output(args.command, args.verbosity):
            return int(args.func(args) or 0)
    except KeyboardInterrupt:
        close_progress_bars()
        print(f"gearpipe {args.command}: interrupted; nothing half-written was kept.", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (GearpipeError, OSError, MemoryError) as err:
        # GearpipeError is ours; OSError (disk full, permission, a read-only file system) names its file.
        close_progress_bars()  # the message starts on a line of its own
        print(f"gearpipe {args.command}: error: {_one_line(err)}", file=sys.stderr)
        return _exit_status(err)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
