"""Write ``cli.rst``: every ``gearpipe`` command's ``--help``, from the parser itself.

Each (sub-)command gets a section holding its help text as printed, so the
page matches the command line word for word; the text is literal (the help
texts are plain preformatted text, not reStructuredText).
"""
import argparse
import os
import textwrap

HEADER = """\
Command line (``gearpipe``)
===========================

Generated at build time from the command's own argparse parser, so it always
matches ``gearpipe COMMAND --help``.  Exit status: 0 success, 1 bad data or
environment (a file, a store, a disk), 2 bad usage (an option value, an output
that exists), 130 interrupted.
"""
UNDERLINES = "-~^\""


def _subcommands(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def _sections(parser, path, depth):
    title = f"``{' '.join(path)}``"
    yield f"{title}\n{UNDERLINES[min(depth, len(UNDERLINES) - 1)] * len(title)}\n"
    yield ".. code-block:: text\n\n" + textwrap.indent(parser.format_help().rstrip(), "   ") + "\n"
    for name, sub in _subcommands(parser):
        yield from _sections(sub, path + [name], depth + 1)


#: Help wrapped at 100 columns, and no terminal colours (argparse colours its help from Python 3.14).
_HELP_ENV = {"COLUMNS": "100", "NO_COLOR": "1"}


def cli_page():
    """The reStructuredText of the page."""
    saved = {key: os.environ.get(key) for key in _HELP_ENV}
    os.environ.update(_HELP_ENV)
    try:
        from gearpipe.cli._main import build_parser

        parser = build_parser()
        return HEADER + "\n" + "\n".join(_sections(parser, ["gearpipe"], 0))
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key)
            else:
                os.environ[key] = value


def write_cli_page(path):
    """Write the page to ``path`` unless it already holds the same text (no needless rebuild)."""
    text = cli_page()
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
