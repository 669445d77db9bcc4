"""One interface for every solver of the docking OCP."""
from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

import numpy as np


class Status(StrEnum):
    """How a solve ended: the one list of statuses (the Rust extension's strings are emitted
    from it at code generation). A ``str``: ``Status.CONVERGED == "converged"``."""

    CONVERGED = "converged"  # a usable optimum within the solver's tolerance
    #: PANOC's gradient rule stopped on its step bound (gamma * ||fpr|| below
    #: ``SolveResult.tolerance``) with a projected gradient above its eps: the clamp on the
    #: bound, or a step size that shrank during the solve, let it stop before eps held. A usable
    #: plan, but not an eps-optimum, so the loop judges it against its warm start as it does a
    #: capped one.
    STEP_BOUND = "step_bound"
    MAX_ITERATIONS = "max_iterations"  # the iteration cap: the best iterate is returned
    MAX_DURATION = "max_duration"  # the wall-clock cap (real-time mode only)
    NOT_FINITE = "not_finite"  # a cost or gradient evaluation was not finite
    COST_ERROR = "cost_error"  # the cost evaluation failed
    INFEASIBLE = "infeasible"  # the baseline reported an infeasible problem
    ERROR = "error"  # anything else: the backend failed or raised

    @property
    def failed(self) -> bool:
        """No usable plan (capped solves still return one)."""
        return self in _FAILED

    @property
    def capped(self) -> bool:
        return self in (Status.MAX_ITERATIONS, Status.MAX_DURATION)


_FAILED = frozenset({Status.NOT_FINITE, Status.COST_ERROR, Status.INFEASIBLE, Status.ERROR})


def check_solve_inputs(name: str, layout, horizon: int, p, nu_warm) -> tuple[np.ndarray, np.ndarray]:
    """The checks every baseline's ``solve`` makes before its backend sees anything: ``p`` a
    finite parameter vector of ``layout`` with nu_min <= nu_max, ``nu_warm`` finite numbers of
    shape (horizon, 3) or (3 horizon,). Returns (p, nu_warm as (horizon, 3)); one-line
    ``ValueError`` naming ``name`` otherwise."""
    p = layout.check(p, name)
    lo, hi = p[layout["nu_min"]], p[layout["nu_max"]]
    if np.any(lo > hi):
        raise ValueError(f"{name}: nu_min {lo} exceeds nu_max {hi}")
    try:
        nu = np.asarray(nu_warm, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: warm start must be numbers") from None
    if nu.shape not in ((horizon, 3), (horizon * 3,)):
        raise ValueError(f"{name}: warm start needs {horizon} x 3 numbers, got shape {nu.shape}")
    nu = nu.reshape(horizon, 3)
    if not np.all(np.isfinite(nu)):
        raise ValueError(f"{name}: warm start is not finite")
    return p, nu


@dataclass(frozen=True)
class SolveOutcome:
    """The result of one solve, in physical units.

    ``nu`` is the plan (N, 3) of body velocities; ``cost`` is J(nu, p) as the solver reports it;
    ``status`` is a :class:`Status` (a string given is converted; an unknown one raises).
    """

    nu: np.ndarray
    cost: float
    status: Status
    iterations: int
    solve_ms: float  # wall time inside the solver
    cpu_ms: float | None = None  # process CPU time of the solve, where measured
    detail: str = ""  # what went wrong, for Status.ERROR
    #: PANOC only: the bound on gamma * ||fpr|| the solve stopped on, and the projected
    #: gradient ||z - clip(z - grad J, 0, 1)|| at its plan, in the scaled z (None elsewhere)
    tolerance: float | None = None
    projected_gradient: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", Status(self.status))

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED

    @property
    def finite(self) -> bool:
        return bool(np.all(np.isfinite(self.nu))) and bool(np.isfinite(self.cost))


class Solver(Protocol):
    """Solves min_U J(U, p) s.t. nu_min <= nu_k <= nu_max, from a warm start."""

    name: str

    def solve(self, p: np.ndarray, nu_warm: np.ndarray) -> SolveOutcome:
        """``p`` from ``ParamLayout.pack``; ``nu_warm`` (N, 3)."""
        ...
