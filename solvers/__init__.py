"""IK solvers behind one interface: ``solvers.make(name, **params).solve(kin, target, q0)``."""

from __future__ import annotations

from robots.errors import UnknownNameError

from .base import FAMILIES, REGISTRY, STATUSES, IKResult, Param, Solver, SingularStep, register
from .loop import DifferentialSolver, error_twist
from . import jacobian  # noqa: F401  (registers its solvers)

for _mod in ("analytic", "ccd", "damped", "qp", "restarts", "fast", "peers"):
    try:
        __import__(f"{__name__}.{_mod}")
    except ModuleNotFoundError as _e:  # a family not written yet; never hide a missing dependency
        if _e.name != f"{__name__}.{_mod}":
            raise

GROUPS = {
    "peers": lambda: sorted(n for n, c in REGISTRY.items() if c.peer),
    "own": lambda: sorted(n for n, c in REGISTRY.items() if not c.peer),
}


def names() -> list[str]:
    """Every registered solver's name, peers included (see :func:`available`)."""
    return sorted(REGISTRY)


def available(name: str) -> tuple[bool, str]:
    """(True, "") when the solver can run here; else (False, the pip command that makes it available)."""
    return get_class(name).available()


def get_class(name: str) -> type[Solver]:
    try:
        return REGISTRY[name]
    except KeyError:
        raise UnknownNameError("solver", name, REGISTRY) from None


def make(name: str, **params) -> Solver:
    """A configured solver. Unknown name or parameter, or a value out of range: ValueError naming the valid ones."""
    return get_class(name)(**params)


__all__ = ["FAMILIES", "GROUPS", "IKResult", "Param", "REGISTRY", "STATUSES", "DifferentialSolver", "SingularStep", "Solver",
           "available", "error_twist", "get_class", "make", "names", "register"]
