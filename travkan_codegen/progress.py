"""The verbs' progress bars: on a terminal only, and gone when the verb fails.

A bar drawn before an error would put a second line beside the one-line error, so a failing
verb clears its bar (``leave=False``) before the CLI prints the error; off a terminal (a pipe, a
CI log, a test) no bar is drawn at all.
"""

from __future__ import annotations

import contextlib
import sys
from typing import Iterator

from tqdm import tqdm


def hidden(quiet: bool) -> bool:
    """No bar when quiet or off a terminal."""
    return quiet or not sys.stderr.isatty()


@contextlib.contextmanager
def progress_bar(total: int | None, desc: str | None = None, unit: str = "it", quiet: bool = False,
                 leave: bool = True) -> Iterator[tqdm]:
    """A tqdm bar on stderr; ``leave=False`` also clears it when the verb succeeds."""
    bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=hidden(quiet), leave=leave)
    try:
        yield bar
    except BaseException:
        bar.leave = False
        bar.close()
        raise
    bar.close()


def reporter(bar: tqdm):
    """The API's progress callback ``(steps done, total)`` drawn on ``bar`` (the total may come late)."""

    def report(n: int, total: int | None) -> None:
        if total is not None and bar.total != total:
            bar.total = total
            bar.refresh()
        bar.update(n)

    return report
