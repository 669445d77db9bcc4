"""The generated PANOC solver (Rust, through pyo3), on the scaled decision vector z in [0, 1]."""
from __future__ import annotations

import time

import numpy as np

from ..ocp import NU, Formulation, Sizes, check_plan
from .base import SolveOutcome


def _extension():
    try:
        from .. import _solver
    except ImportError as exc:  # pragma: no cover - only without a build
        raise RuntimeError("the compiled solver autoberth._solver is missing: run ./build.sh") from exc
    return _solver


def compiled_sizes() -> Sizes:
    """The sizes the compiled extension was generated for."""
    ext = _extension()
    return Sizes(**ext.SIZES) if hasattr(ext, "SIZES") else Sizes()


class PanocSolver:
    """PANOC from optimization_engine on the docking cost.

    Parameters
    ----------
    backend : "native" evaluates the hand-written cost and adjoint gradient (fast, skips dead
        terms); "casadi" the C code opengen generated from the same CasADi formulation.
    tolerance, lbfgs_memory, max_iterations, max_duration_ms : PANOC settings (run time).
    """

    # Measured on the shipped scenarios against warm-started IPOPT-MS (README "Tuning"):
    # on 748 paired steps of the five scenarios, tolerance 1e-5 leaves 14-25 % of steps more than
    # 1 % (and 1e-3) above IPOPT's cost, 2e-6 1.6 %, 1e-6 0.4 % (median 0.8 ms), 5e-7 the same at
    # 1.7x the time. L-BFGS memory 20 cuts the p95 against 10; 40 adds nothing. The time cap
    # (4.5 ms) bounds the tail, which sits in the final approach alongside the pier; it returns
    # the best iterate, and the controller keeps its warm start if that was better.
    def __init__(self, sizes: Sizes | None = None, *, backend: str = "native", tolerance: float = 1e-6,
                 lbfgs_memory: int = 20, max_iterations: int = 1000,
                 max_duration_ms: float | None = 4.5):
        ext = _extension()
        self.name = "panoc" if backend == "native" else "panoc-casadi"
        self.form = Formulation(Sizes() if sizes is None else sizes)
        if self.form.layout.size != ext.N_PARAMETERS or self.form.sizes.n_decision != ext.N_DECISION:
            raise RuntimeError(
                f"the compiled solver has {ext.N_PARAMETERS} parameters and {ext.N_DECISION} decision "
                f"variables, but sizes {self.form.sizes.tag()} need {self.form.layout.size} and "
                f"{self.form.sizes.n_decision}: run ./build.sh to regenerate it")
        self._solver = ext.Solver(tolerance=tolerance, lbfgs_memory=lbfgs_memory,
                                  max_iterations=max_iterations, max_duration_ms=max_duration_ms,
                                  backend=backend)

    def _z(self, nu: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self.form.scale(nu, p)

    def _nu(self, z: np.ndarray, p: np.ndarray) -> np.ndarray:
        lay = self.form.layout
        lo, hi = p[lay["nu_min"]], p[lay["nu_max"]]
        return (lo + (hi - lo) * np.asarray(z).reshape(-1, NU))

    def _check(self, p, nu) -> tuple[np.ndarray, np.ndarray]:
        """Validate p (layout shape, finite, nu_min < nu_max) and a plan ((N, 3) or flat 3N,
        finite). Bad input raises ValueError naming the problem: it is a caller bug, and the
        scaling divides by nu_max - nu_min."""
        lay = self.form.layout
        p = np.ascontiguousarray(lay.check(p, self.name), dtype=float)
        lo, hi = p[lay["nu_min"]], p[lay["nu_max"]]
        if not np.all(lo < hi):
            raise ValueError(f"{self.name}: nu_max must exceed nu_min in every component (PANOC "
                             f"works on z = (nu - nu_min) / (nu_max - nu_min)), got nu_min "
                             f"{lo.tolist()}, nu_max {hi.tolist()}")
        return p, check_plan(nu, self.form.sizes.horizon, self.name, "warm start")

    def solve(self, p: np.ndarray, nu_warm: np.ndarray) -> SolveOutcome:
        """One solve from ``nu_warm``; ValueError for bad input (see ``_check``)."""
        p, nu_warm = self._check(p, nu_warm)
        z0 = np.ascontiguousarray(self._z(nu_warm, p))
        c0 = time.process_time()
        r = self._solver.solve(p, z0)
        cpu = (time.process_time() - c0) * 1000.0
        return SolveOutcome(nu=self._nu(r.z, p), cost=float(r.cost), status=r.status,
                            iterations=int(r.iterations), solve_ms=float(r.solve_time_ms), cpu_ms=cpu)

    def cost(self, p: np.ndarray, nu: np.ndarray) -> float:
        """J(nu, p) as the compiled solver evaluates it (NaN if it overflows)."""
        p, nu = self._check(p, nu)
        return float(self._solver.cost(np.ascontiguousarray(self._z(nu, p)), p))
