"""Solver backends behind one interface: PANOC (generated, Rust), the CasADi baselines and
acados (SQP and RTI, ``solvers.acados``).

``REGISTRY`` is the one list of solvers (name -> factory): the command line, the benchmark and
the public API all read it. Each name is defined by its class (``PanocSolver.NAMES``, the
``name`` of each CasADi baseline).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from .acados import ACADOS_BASELINES
from .base import SolveOutcome, Solver, Status
from .casadi_nlp import BASELINES
from .casadi_nlp import description as _baseline_description
from .panoc import PanocSettings, PanocSolver

__all__ = ["REGISTRY", "SOLVER_NAMES", "PanocSettings", "SolveOutcome", "Solver", "SolverInfo",
           "Status", "make_solver"]


@dataclass(frozen=True)
class SolverInfo:
    """A registered solver: its name, what it is, and how to build one."""

    name: str
    description: str
    factory: Callable[..., Solver]  # (sizes, realtime) -> Solver


def _panoc(backend: str) -> Callable[..., Solver]:
    def factory(sizes, realtime: bool) -> Solver:
        settings = PanocSettings.realtime() if realtime else PanocSettings()
        return PanocSolver(sizes, backend=backend, settings=settings)
    return factory


def _baseline(name: str) -> Callable[..., Solver]:
    from .casadi_nlp import make

    return lambda sizes, realtime: make(name, sizes)


def _acados(name: str) -> Callable[..., Solver]:
    from .acados import make

    return lambda sizes, realtime: make(name, sizes)


REGISTRY: dict[str, SolverInfo] = {
    **{name: SolverInfo(name, PanocSolver.DESCRIPTIONS[backend], _panoc(backend))
       for backend, name in PanocSolver.NAMES.items()},
    **{name: SolverInfo(name, _baseline_description(name), _baseline(name)) for name in BASELINES},
    **{name: SolverInfo(name, cls.description, _acados(name)) for name, cls in ACADOS_BASELINES.items()},
}
SOLVER_NAMES: tuple[str, ...] = tuple(REGISTRY)


def make_solver(name: str, sizes=None, *, realtime: bool = False) -> Solver:
    """A solver by name (see ``SOLVER_NAMES``).

    ``realtime`` gives PANOC its wall-clock cap (``PanocSettings.REALTIME_CAP_MS``); the
    baselines have none and run to convergence or their iteration limit.
    """
    info = REGISTRY.get(name)
    if info is None:
        raise ValueError(f"unknown solver {name!r}; choose one of {', '.join(SOLVER_NAMES)}")
    return info.factory(sizes, realtime)
