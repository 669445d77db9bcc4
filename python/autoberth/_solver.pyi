"""Typed stub for the compiled extension ``autoberth._solver`` (rust/autoberth-solver/src/lib.rs).

Hand-written: keep it in step with the ``#[pyclass]``/``#[pyfunction]`` items of lib.rs.
Arrays are 1-D, C-contiguous float64; anything else raises TypeError (wrong dtype or number of
dimensions) or ValueError (not contiguous, wrong length, non-finite entry).
"""
from typing import Final, Literal, TypedDict, final

import numpy as np
from numpy.typing import NDArray

__all__ = ["Solver", "SolveResult", "build_profile", "ENGINE_VERSION", "RUSTFLAGS", "N_DECISION", "N_PARAMETERS",
           "SIZES"]

_BackendName = Literal["native", "casadi"]

#: Number of decision variables, 3 N (scaled controls z in [0, 1]).
N_DECISION: Final[int]
#: Length of the parameter vector (layout in ``autoberth.ocp.ParamLayout``).
N_PARAMETERS: Final[int]
#: The optimization_engine version linked in (read from Cargo.lock at build time).
ENGINE_VERSION: Final[str]
RUSTFLAGS: Final[str]  # the compiler flags of this build (build.sh: -C target-cpu=native)
class _Sizes(TypedDict):
    """The fields of ``autoberth.ocp.Sizes``, so ``Sizes(**SIZES)`` type-checks."""

    horizon: int
    dt: float
    n_static: int
    n_moving: int
    n_path: int
    n_boundary: int

#: The sizes the solver was generated for (a plain dict at run time).
SIZES: Final[_Sizes]

def build_profile() -> Literal["release", "debug"]:
    """The cargo profile this extension was built with."""

@final
class SolveResult:
    """The result of one solve (read-only)."""

    @property
    def nu(self) -> NDArray[np.float64]:
        """The plan in physical units, nu_min + (nu_max - nu_min) z, flat (3N)."""
    @property
    def z(self) -> NDArray[np.float64]:
        """Scaled decision vector in [0, 1]^(3N): the best iterate found (the warm start on error)."""
    @property
    def cost(self) -> float:
        """Cost at ``z`` (NaN when the solver failed)."""
    @property
    def status(self) -> str:
        """A value of ``autoberth.solvers.Status`` (the strings are emitted from it)."""
    @property
    def iterations(self) -> int:
        """PANOC iterations, over all the solve's restarts."""
    @property
    def solve_time_ms(self) -> float:
        """Wall time inside the solver, milliseconds."""
    @property
    def norm_fpr(self) -> float:
        """Norm of the fixed-point residual (scaled); NaN when the solver failed."""
    @property
    def tolerance(self) -> float:
        """The bound on gamma * ||fpr|| this solve (its last restart) stopped on: ``Solver.tolerance``, or with a
        ``gradient_tolerance`` eps, eps * 0.95 / L_0 clamped to [tolerance, max(tolerance,
        max_tolerance)] (L_0: OpEn's initial Lipschitz estimate at the warm start)."""
    @property
    def projected_gradient(self) -> float:
        """||z - clip(z - grad J(z), 0, 1)|| at ``z``, the measure ``gradient_tolerance`` is
        about; NaN when the solver failed. Above eps on a solve that met its step bound (after
        its restarts), the status is ``step_bound``, not ``converged``."""

@final
class Solver:
    """PANOC on the docking cost, with run-time settings.

    Raises ValueError for ``tolerance``, ``gradient_tolerance`` (unless None) or
    ``max_tolerance`` <= 0 or non-finite, ``lbfgs_memory`` outside 1..500,
    ``max_iterations == 0``, ``max_duration_ms <= 0`` or non-finite, ``max_restarts`` above
    100, or an unknown backend
    (negative integers raise OverflowError).
    """

    def __new__(
        cls,
        *,
        tolerance: float,
        gradient_tolerance: float | None,
        max_tolerance: float,
        lbfgs_memory: int,
        max_iterations: int,
        max_duration_ms: float | None,
        max_restarts: int,
        backend: str,  # "native" or "casadi"; anything else raises ValueError
    ) -> Solver:
        """Every setting is required: the defaults live in ``autoberth.solvers.PanocSettings``
        (``autoberth.solvers.panoc.compiled_solver`` fills them in)."""
    @property
    def n_decision(self) -> int: ...
    @property
    def n_parameters(self) -> int: ...
    @property
    def backend(self) -> _BackendName: ...
    @property
    def tolerance(self) -> float: ...
    @property
    def gradient_tolerance(self) -> float | None: ...
    @property
    def max_tolerance(self) -> float: ...
    @property
    def lbfgs_memory(self) -> int: ...
    @property
    def max_iterations(self) -> int: ...
    @property
    def max_duration_ms(self) -> float | None: ...
    @property
    def max_restarts(self) -> int: ...
    def solve(self, params: NDArray[np.float64], z0: NDArray[np.float64]) -> SolveResult:
        """Solve from the warm start ``z0`` (clipped into [0, 1]); the GIL is released."""
    def solve_plan(self, params: NDArray[np.float64], nu_warm: NDArray[np.float64]) -> SolveResult:
        """Solve from the warm start plan ``nu_warm`` (physical units, flat 3N), scaled to z
        here; ValueError unless nu_min < nu_max in every component."""
    def cost(self, z: NDArray[np.float64], params: NDArray[np.float64]) -> float:
        """J(z, p); NaN if the evaluation failed."""
    def gradient(self, z: NDArray[np.float64], params: NDArray[np.float64]) -> NDArray[np.float64]:
        """dJ/dz at (z, p); all NaN if the evaluation failed."""
    def time_evaluations(
        self, z: NDArray[np.float64], params: NDArray[np.float64], repeats: int = 1000
    ) -> tuple[float, float]:
        """Mean microseconds of one cost and one gradient evaluation, timed in Rust."""
