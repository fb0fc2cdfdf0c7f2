"""User-facing errors: the CLI prints them as one line and exits with code 2."""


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
