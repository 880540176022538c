"""Exceptions that the command line turns into clear one-line messages.

The library raises these; only :mod:`wtftc.cli` prints them. A
:class:`ConfigError` carries *every* problem found in a config at once, one
line each, in the form ``file:line: dotted.key: what is wrong (got X;
expected ...)``.
"""

from __future__ import annotations

__all__ = ["WtftcError", "UsageError", "ConfigError", "Interrupted"]


class WtftcError(Exception):
    """Base of the errors wtftc expects and reports without a traceback."""

    exit_code: int = 1


class UsageError(WtftcError):
    """A mistake of the user that is not in a config file: a bad file given to a
    command (a corrupt controller, random bytes in ``metrics.csv``), a folder
    that another sweep holds, a request that cannot fit. Exit code 2."""

    exit_code = 2


class Interrupted(KeyboardInterrupt):
    """SIGTERM/SIGHUP, delivered like Ctrl-C (``KeyboardInterrupt``) so that every
    ``finally`` runs; :attr:`signum` is the signal number."""

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(f"signal {signum}")


class ConfigError(WtftcError, ValueError):
    """One or more problems in a configuration file or value.

    Parameters
    ----------
    problems : list of str
        One line per problem, ``file:line: dotted.key: message``.
    """

    exit_code = 2

    def __init__(self, problems: list[str] | str):
        if isinstance(problems, str):
            problems = [problems]
        self.problems: list[str] = list(problems)
        super().__init__("\n".join(self.problems))
