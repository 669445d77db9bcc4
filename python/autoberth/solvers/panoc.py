"""The generated PANOC solver (Rust, through pyo3), on the scaled decision vector z in [0, 1]."""
from __future__ import annotations

import importlib.util
import json
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..ocp import NU, Formulation, Sizes, check_plan
from .base import SolveOutcome

#: environment variable: load the compiled solver from this file instead of the installed one
#: (the scaling study runs each size's build in its own process this way)
EXTENSION_ENV = "AUTOBERTH_SOLVER_EXTENSION"
_LOADED = None


def extension():
    """The compiled solver module (``autoberth._solver``, or the file named by
    ``AUTOBERTH_SOLVER_EXTENSION``), loaded once per process."""
    global _LOADED
    if _LOADED is None:
        path = os.environ.get(EXTENSION_ENV)
        if path:
            spec = importlib.util.spec_from_file_location("autoberth._solver", path)
            if spec is None or spec.loader is None or not Path(path).is_file():
                raise RuntimeError(f"{EXTENSION_ENV}={path}: no such compiled solver")
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            _LOADED = module
        else:
            try:
                from .. import _solver
            except ImportError as exc:  # pragma: no cover - only without a build
                raise RuntimeError("the compiled solver autoberth._solver is missing: run ./build.sh") from exc
            _LOADED = _solver
    return _LOADED




def compiled_solver(backend: str = "native", settings: PanocSettings | None = None, **overrides):
    """The compiled extension's ``Solver`` with ``settings`` (default ``PanocSettings()``) and
    single fields overridden, e.g. ``compiled_solver(max_iterations=3)``."""
    settings = replace(settings or PanocSettings(), **overrides)
    return extension().Solver(**settings.kwargs(), backend=backend)


def compiled_sizes() -> Sizes:
    """The sizes the compiled extension was generated for."""
    ext = extension()
    return Sizes(**ext.SIZES) if hasattr(ext, "SIZES") else Sizes()


@dataclass(frozen=True)
class PanocSettings:
    """PANOC's run-time settings: the one place their defaults are defined.

    By default PANOC stops on its tolerance or on ``max_iterations``, never on the clock, so a
    run depends only on its inputs. :meth:`realtime` adds the wall-clock cap for use on a boat.

    The stopping test is OpEn's: gamma * ||fpr|| below a bound, where gamma = 0.95 / L is the
    step size and fpr = (z - proj(z - gamma grad J)) / gamma the fixed-point residual, about
    the projected gradient. A fixed bound on gamma * ||fpr|| lets a stiff step (large L: the
    hull close to a pier) stop with a gradient left that is L times the bound, and that is
    where the plans fell short of the optimum. With ``gradient_tolerance`` eps, each solve's
    bound is eps * gamma_0 (gamma_0 = 0.95 / L_0, OpEn's first step size, from the same
    finite-difference estimate at the warm start), clamped to [``tolerance``,
    max(``tolerance``, ``max_tolerance``)]. What that does:

    - where the clamp does not bind and gamma stays gamma_0, it bounds the projected gradient
      by about eps;
    - where the floor ``tolerance`` binds (a stiff step) or gamma shrinks during the solve
      (OpEn raises its estimate of L as it goes: half the solves of a loop), only by
      ``tolerance`` / gamma, which is more than eps;
    - where the ceiling ``max_tolerance`` binds (a soft step), by less than eps.

    So the projected gradient is checked when the bound is met. A solve above eps has status
    ``step_bound``, not ``converged`` (half the solves of a closed loop at the defaults), and
    the controller judges its plan against the warm start as it does a capped one. With
    ``max_restarts`` > 0 such a solve goes on from its plan with a bound from a fresh gamma_0
    there, within the same iteration and time caps: that removes the plans far above the
    optimum on replayed problems, but is off by default (docs/results.md says why).

    Each solve reports its bound and its projected gradient (``SolveOutcome.tolerance``,
    ``SolveOutcome.projected_gradient``). None: the fixed bound ``tolerance`` (OpEn's own
    rule), and every solve that meets it is ``converged``. See the README's lever table and
    docs/results.md (work-precision) for the measurements behind the defaults.
    """

    tolerance: float = 2e-6
    gradient_tolerance: float | None = 3e-3
    max_tolerance: float = 1e-5
    lbfgs_memory: int = 20
    max_iterations: int = 1000  # over all of a solve's restarts
    max_duration_ms: float | None = None  # wall-clock cap; None = reproducible
    #: under the gradient rule, how many times a solve that met its bound with the projected
    #: gradient above eps goes on from its plan with a fresh bound (0: it ends ``step_bound``).
    #: Off by default: see docs/results.md, "An honest stopping rule", for why.
    max_restarts: int = 0

    #: ms, the wall-clock cap of real-time mode: it bounds the tail (the final approach
    #: alongside the pier) and returns the best iterate; the controller keeps its warm start if
    #: that was better.
    REALTIME_CAP_MS: ClassVar[float] = 4.5

    @classmethod
    def realtime(cls, cap_ms: float | None = None, **overrides) -> PanocSettings:
        """The defaults with the wall-clock cap (``REALTIME_CAP_MS`` unless given)."""
        return cls(max_duration_ms=cls.REALTIME_CAP_MS if cap_ms is None else cap_ms, **overrides)

    def kwargs(self) -> dict:
        """Keyword arguments of ``autoberth._solver.Solver``."""
        return {"tolerance": self.tolerance, "gradient_tolerance": self.gradient_tolerance,
                "max_tolerance": self.max_tolerance, "lbfgs_memory": self.lbfgs_memory,
                "max_iterations": self.max_iterations, "max_duration_ms": self.max_duration_ms,
                "max_restarts": self.max_restarts}


class PanocSolver:
    """PANOC from optimization_engine on the docking cost.

    Parameters
    ----------
    backend : "native" evaluates the hand-written cost and adjoint gradient (fast, skips dead
        terms); "casadi" the C code opengen generated from the same CasADi formulation.
    settings : :class:`PanocSettings` (default: reproducible, no clock).
    **overrides : single fields of the settings, e.g. ``tolerance=1e-7``.
    """

    #: backend -> solver name (the registry's names for PANOC)
    NAMES: ClassVar[dict[str, str]] = {"native": "panoc", "casadi": "panoc-casadi"}
    DESCRIPTIONS: ClassVar[dict[str, str]] = {
        "native": "PANOC (Rust), hand-written cost and exact adjoint gradient",
        "casadi": "PANOC (Rust) on the C code opengen generated from the same formulation",
    }

    def __init__(self, sizes: Sizes | None = None, *, backend: str = "native",
                 settings: PanocSettings | None = None, **overrides):
        ext = extension()
        if backend not in self.NAMES:
            raise ValueError(f"backend must be {' or '.join(map(repr, self.NAMES))}, got "
                             f"{json.dumps(str(backend))}")
        self.name = self.NAMES[backend]
        self.form = Formulation(Sizes() if sizes is None else sizes)
        if self.form.layout.size != ext.N_PARAMETERS or self.form.sizes.n_decision != ext.N_DECISION:
            raise RuntimeError(
                f"the compiled solver has {ext.N_PARAMETERS} parameters and {ext.N_DECISION} decision "
                f"variables, but sizes {self.form.sizes.tag()} need {self.form.layout.size} and "
                f"{self.form.sizes.n_decision}: run ./build.sh to regenerate it")
        settings = replace(settings or PanocSettings(), **overrides)
        self.settings = settings
        self._solver = compiled_solver(backend, settings)
        n = self.form.sizes.horizon
        self._plan_shapes = ((n, NU), (n * NU,))

    def _z(self, nu: np.ndarray, p: np.ndarray) -> np.ndarray:
        """z of a plan; p and nu come through ``_check``, so they are not checked again."""
        return self.form.scale_checked(nu, p)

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
        """One solve from ``nu_warm``; ValueError for bad input (see ``_check``).

        The extension checks, scales and unscales (one crossing into Rust per call); only when
        it refuses the input does ``_check`` run, to name what is wrong, or to convert an input
        that is valid but not a float64 vector."""
        c0 = time.process_time()
        try:
            if getattr(nu_warm, "shape", None) not in self._plan_shapes:
                raise ValueError  # (3, N) would ravel to the right length
            r = self._solver.solve_plan(p, np.ravel(nu_warm))
        except (TypeError, ValueError):
            p, nu_warm = self._check(p, nu_warm)  # raises ValueError naming the problem
            r = self._solver.solve_plan(p, np.ascontiguousarray(nu_warm.ravel()))
        cpu = (time.process_time() - c0) * 1000.0
        return SolveOutcome(nu=r.nu.reshape(-1, NU), cost=float(r.cost), status=r.status,
                            iterations=int(r.iterations), solve_ms=float(r.solve_time_ms), cpu_ms=cpu,
                            tolerance=float(r.tolerance), projected_gradient=float(r.projected_gradient))

    def time_evaluations(self, nu: np.ndarray, p: np.ndarray, repeats: int = 1000) -> tuple[float, float]:
        """Mean microseconds of one cost and one gradient evaluation at the plan ``nu``."""
        p, nu = self._check(p, nu)
        return self._solver.time_evaluations(np.ascontiguousarray(self._z(nu, p)), p, repeats)

    def cost(self, p: np.ndarray, nu: np.ndarray) -> float:
        """J(nu, p) as the compiled solver evaluates it (NaN if it overflows)."""
        p, nu = self._check(p, nu)
        return float(self._solver.cost(np.ascontiguousarray(self._z(nu, p)), p))
