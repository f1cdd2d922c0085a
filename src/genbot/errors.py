"""The one error type users see: the CLI prints its message as a single line and exits with 2."""


class GenbotError(Exception):
    """Bad input or an unusable file. The message names the argument or file and what was expected."""
