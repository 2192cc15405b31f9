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


def cli_page():
    """The reStructuredText of the page (help wrapped at 100 columns)."""
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"
    try:
        from gearpipe.cli._main import build_parser

        parser = build_parser()
        return HEADER + "\n" + "\n".join(_sections(parser, ["gearpipe"], 0))
    finally:
        if old is None:
            os.environ.pop("COLUMNS")
        else:
            os.environ["COLUMNS"] = old


def write_cli_page(path):
    """Write the page to ``path`` unless it already holds the same text (no needless rebuild)."""
    text = cli_page()
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
