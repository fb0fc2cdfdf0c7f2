"""User-facing errors: the CLI prints them as one line and exits with code 2."""


class InputError(Exception):
    """Bad input from the user (a file, an argument, a value).

    The message must name the offending file or argument; the CLI prints
    ``travkan-codegen: error: <message>`` and exits 2, without a traceback.
    """
