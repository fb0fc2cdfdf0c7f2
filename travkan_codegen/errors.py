"""User-facing errors: the CLI prints them as one line and exits with code 2."""

import argparse
import sys


class InputError(Exception):
    """Bad input from the user (a file, an argument, a value).

    The message must name the offending file or argument; the CLI prints
    ``travkan-codegen: error: <message>`` and exits 2, without a traceback.
    """


MAX_JOBS = 256  # worker processes: far beyond any machine this runs on, short of a fork bomb


def check_count(value: int, arg: str, low: int = 1, high: int = MAX_JOBS) -> int:
    """``value`` if it lies in low..high, else the InputError naming ``arg``."""
    if not low <= value <= high:
        raise InputError(f"{arg} {value}: must be in {low}..{high}")
    return value


def one_line(text: str) -> str:
    """A message as one printable line: a name or path read from a file may hold line breaks,
    U+2028 or terminal escapes, which are shown escaped instead."""
    return "".join(ch if ch.isprintable() else ascii(ch)[1:-1] for ch in text)


class Parser(argparse.ArgumentParser):
    """argparse with the CLI's one-line errors: a bad argument is one line and exit 2, like every
    other refusal (argparse would print the usage block first). Sub-parsers inherit the class."""

    def error(self, message: str):
        print(f"travkan-codegen: error: {one_line(message)} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(2)
