"""The project's exception types: one base class, a few kinds under it.

Every error raised on user input derives from :class:`IKBenchError`. The input
errors also derive from :class:`ValueError`, so ``except ValueError`` keeps working
for callers who do not know the project's types.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class IKBenchError(Exception):
    """Base class of every error ikbench raises on purpose."""


class InputError(IKBenchError, ValueError):
    """A value given by the user is out of range, malformed or unknown."""


class UnknownNameError(InputError):
    """A name (robot, solver, suite, site, parameter) that is not one of the valid choices."""

    def __init__(self, kind: str, name: object, valid: Iterable[str], where: str = ""):
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        super().__init__(unknown_message(kind, name, self.valid, where))


class ModelError(InputError):
    """A robot model file that is missing or that MuJoCo cannot compile."""


class SolverError(IKBenchError):
    """A solver failed in a way that is not a property of the target (a bug or a broken peer)."""


class PeerUnavailableError(IKBenchError):
    """A peer library that a solver adapter needs is not installed."""


class RunError(InputError):
    """A results directory, option or rules file given to the harness is not usable."""


def unknown_message(kind: str, name: object, valid: Iterable[str], where: str = "") -> str:
    """Format "unknown robot 'pandda'; known: a, b, c; did you mean 'panda'?".

    ``where`` (for example "in arm.xml") is put after the name when given.
    """
    valid = sorted(valid)
    at = f" {where}" if where else ""
    msg = f"unknown {kind} {name!r}{at}; known: {', '.join(valid) if valid else '(none)'}"
    close = difflib.get_close_matches(str(name), valid, n=1, cutoff=0.6)
    if close:
        msg += f"; did you mean {close[0]!r}?"
    return msg
