"""Solver backends behind one interface: PANOC (generated, Rust) and the CasADi baselines."""
from .base import SolveOutcome, Solver

__all__ = ["SolveOutcome", "Solver", "make_solver", "SOLVER_NAMES"]

SOLVER_NAMES = ("panoc", "panoc-casadi", "ipopt-ss", "ipopt-ms", "fatrop")


def make_solver(name: str, sizes=None) -> Solver:
    """A solver by name (see SOLVER_NAMES)."""
    if name == "panoc":
        from .panoc import PanocSolver
        return PanocSolver(sizes, backend="native")
    if name == "panoc-casadi":
        from .panoc import PanocSolver
        return PanocSolver(sizes, backend="casadi")
    if name in ("ipopt-ss", "ipopt-ms", "fatrop"):
        from . import casadi_nlp
        return casadi_nlp.make(name, sizes)
    raise ValueError(f"unknown solver {name!r}; choose one of {', '.join(SOLVER_NAMES)}")
