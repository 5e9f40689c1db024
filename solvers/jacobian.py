"""Jacobian-based differential methods of the lecture notes: each writes only its step."""

from __future__ import annotations

import numpy as np

from .base import DifferentialSolver, Param, positive, register


@register
class DLS(DifferentialSolver):
    """Damped least squares: dq = J^T (J J^T + lambda^2 I)^-1 e.

    The m x m system is solved (never inverted); at a singular configuration the step is
    bounded by |dq| <= |e| / (2 lambda).
    """

    name = "dls"
    description = "damped least squares, dq = J^T (J J^T + lambda^2 I)^-1 e"
    PARAMS = {"damping": Param(0.05, positive, "> 0", "lambda [rad/m]")}

    def step(self, J, e, q):
        A = J @ J.T
        A.flat[:: A.shape[0] + 1] += self.damping * self.damping
        return J.T @ np.linalg.solve(A, e)
