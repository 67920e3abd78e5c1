"""The two kinds of clean failure the CLI turns into exit status 2."""


class DotpuzzleError(Exception):
    """Base of every error dotpuzzle reports to the user as one line."""


class UsageError(DotpuzzleError):
    """A bad option or option value."""


class InputError(DotpuzzleError):
    """A photo or template that cannot be used: the message names the file and the problem."""
