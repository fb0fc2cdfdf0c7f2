"""One module per CLI verb; each exposes ``register(subparsers)``.

The CLI discovers the modules here, so adding a verb means adding a file.
A module's ``register`` adds its sub-parser and sets ``func`` (args -> int).
Here too is what makes the library's messages the CLI's: the flag of each parameter, read off the
verbs' own parsers (``flag_spelling``), and argparse's errors as one line (``Parser``).
"""

from __future__ import annotations

import argparse
import sys

from ..errors import one_line


class Parser(argparse.ArgumentParser):
    """argparse with the CLI's one-line errors: a bad argument is one line and exit 2, like every
    other refusal (argparse would print the usage block first). Sub-parsers inherit the class."""

    def error(self, message: str):
        print(f"travkan-codegen: error: {one_line(message)} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(2)


def _flags(parser: argparse.ArgumentParser) -> dict[str, str]:
    """Each option's destination -> its long flag (``max_auc_drop`` -> ``--max-auc-drop``)."""
    return {a.dest: max(a.option_strings, key=len) for a in parser._actions
            if a.option_strings and a.dest != argparse.SUPPRESS and a.dest != "help"}


def flag_spelling(parser: argparse.ArgumentParser, verb: str) -> dict[str, str]:
    """How the library's messages name parameters under ``verb``: by the verb's flag, else by the flag
    another verb gives the parameter (a remedy that points at ``features``), else the Python name."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    names: dict[str, str] = {}
    for other in sub.choices.values():
        names.update(_flags(other))
    return {**names, **_flags(sub.choices[verb])}
