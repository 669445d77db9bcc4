"""One interface for every solver of the docking OCP."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

# Statuses that mean "the returned plan is a usable optimum"; anything else is still returned,
# and the controller decides (a capped solve that improved on its warm start is kept).
CONVERGED = frozenset({"converged"})


@dataclass(frozen=True)
class SolveOutcome:
    """The result of one solve, in physical units.

    ``nu`` is the plan (N, 3) of body velocities; ``cost`` is J(nu, p) as the solver reports it;
    ``status`` is one of "converged", "max_iterations", "max_duration", "not_finite",
    "cost_error", "infeasible", "error".
    """

    nu: np.ndarray
    cost: float
    status: str
    iterations: int
    solve_ms: float  # wall time inside the solver
    cpu_ms: float | None = None  # process CPU time of the solve, where measured

    @property
    def converged(self) -> bool:
        return self.status in CONVERGED

    @property
    def finite(self) -> bool:
        return bool(np.all(np.isfinite(self.nu))) and bool(np.isfinite(self.cost))


class Solver(Protocol):
    """Solves min_U J(U, p) s.t. nu_min <= nu_k <= nu_max, from a warm start."""

    name: str

    def solve(self, p: np.ndarray, nu_warm: np.ndarray) -> SolveOutcome:
        """``p`` from ``ParamLayout.pack``; ``nu_warm`` (N, 3)."""
        ...
