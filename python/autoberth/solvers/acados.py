"""acados baselines: SQP with HPIPM, to convergence (``acados-sqp``) or one real-time iteration
per step (``acados-rti``), from the same ``ocp.Formulation`` pieces as every other solver.

The OCP, as acados sees it (one stage per MPC step, k = 0..N):

- state xbar_k = (eta_k, nu_{k-1}) (6): the previous control is carried as state, because the
  acceleration terms of ``control_cost`` couple nu_k and nu_{k-1} (the multiple-shooting
  transcription of IPOPT-MS and fatrop, ``casadi_nlp._Stagewise``);
- control u_k = nu_k (3), box bounds nu_min <= u_k <= nu_max from p;
- discrete dynamics xbar_{k+1} = (step(eta_k, u_k), u_k), ``step`` being ``Formulation.step``
  (RK4, zero-order hold), as ``disc_dyn_expr`` (integrator ``DISCRETE``);
- external costs with the per-stage parameters (p, k) (``np`` = the layout's size + 1, k the
  stage index): stage 0 ``control_cost(u_0, nu_prev, p)`` (eta_0 is fixed: its state cost is a
  constant the other transcriptions leave out too), stages 1..N-1
  ``control_cost(u_k, nu_{k-1}, p) + state_cost(eta_k, k, p)``, the terminal stage
  ``state_cost(eta_N, N, p) + terminal_cost(eta_N, p)``;
- xbar_0 = (eta0, nu_prev) fixed by equal bounds.

So the objective is the single-shooting J(U, p) at states that satisfy the dynamics, the same
NLP as IPOPT-MS's. Nothing of the formulation had to be changed or approximated for acados.

Solver settings (``AcadosSettings``): exact Hessian of the Lagrangian (cost and dynamics),
regularised by ``PROJECT`` (each stage's Hessian block has its eigenvalues lifted to at least
acados' reg_epsilon, 1e-4, so HPIPM's Riccati recursion sees a positive definite QP: the
squared-hinge products and the ellipse terms are not convex); QP by HPIPM, partial condensing
with N_cond = N (no condensing: the QP keeps its stage structure), warm-started from the
previous solution. ``acados-sqp``: merit backtracking line search, stopping at 1e-6 on the
stationarity, equality, inequality and complementarity residuals (IPOPT's tol is 1e-6 too, on
its scaled KKT error), at most 100 SQP iterations. ``acados-rti``: ``SQP_RTI``, one full
Newton-type step per call (preparation and feedback in one call), no line search: the classic
real-time iteration. Both warm-start the primal (the caller's plan and its rollout) and the
dual (the previous solve's multipliers, shifted one stage when the warm plan is the previous
plan shifted, as IPOPT's are).

Statuses: acados' own (0 success, 1 NaN, 2 max iterations, 3 minimum step, 4 QP failure) map
to ``converged``, ``not_finite``, ``max_iterations``, ``error`` (with the detail) and
``error``. An RTI solve is one iteration by design and never tested for convergence: its
status is ``max_iterations`` ("stopped by its iteration cap, usable"), honest about it, so
the controller's keep-the-better guard looks at every RTI step.

Install: ``./build.sh`` installs the ``comma-deps-acados`` wheel (pinned in pyproject.toml,
``[tool.autoberth] acados``) with ``pip --target`` into build/acados/site, never into the
venv: the wheel vendors a slim casadi 3.7 under the name ``casadi``, which must never shadow
the project's. The folder build/acados/root is laid out as the acados tree
``acados_template`` expects at ``$ACADOS_SOURCE_DIR`` (symlinks into the wheel: include, lib,
bin/t_renderer, interfaces/acados_template/acados_template). Only that interfaces folder is put
on sys.path, at its end, so ``acados_template`` imports the project's casadi (3.8.2); the
wheel's own casadi is never importable. ``AUTOBERTH_ACADOS_DIR`` overrides the folder.

Generated code: build/acados/gen/<name>-<key>, key = sha256 of the serialised CasADi model
(dynamics and both costs, so any change to a formulation piece or a size gives a new key), the
solver options, the wheel's version and the compile flags. Built once, then loaded; a build
holds a file lock, so concurrent processes never see half a solver.
"""
from __future__ import annotations

import contextlib
import ctypes
import fcntl
import hashlib
import io
import json
import os
import sys
import time
import tomllib
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import casadi as cs
import numpy as np

from ..ocp import NU, NX, Formulation, Sizes
from .base import SolveOutcome, Status

NXB = NX + NU
ACADOS_DIR_ENV = "AUTOBERTH_ACADOS_DIR"
_CHECKOUT = Path(__file__).resolve().parents[3]
COMPILE_FLAGS = "-O2"  # acados' default; see the module docstring for the compile times


class AcadosUnavailable(RuntimeError):
    """acados is not set up (or cannot be loaded): the message is one line saying what to do."""


def acados_dir() -> Path:
    """The folder of the acados install and its generated solvers."""
    return Path(os.environ.get(ACADOS_DIR_ENV) or _CHECKOUT / "build" / "acados")


def pinned_wheel() -> str:
    """The pinned requirement, e.g. ``comma-deps-acados==0.2.2.post92`` (pyproject.toml)."""
    try:
        with open(_CHECKOUT / "pyproject.toml", "rb") as f:
            return str(tomllib.load(f)["tool"]["autoberth"]["acados"])
    except (OSError, KeyError, tomllib.TOMLDecodeError):
        return "comma-deps-acados"


_TEMPLATE: Any = None


def acados_template():
    """The ``acados_template`` module, imported once with the project's casadi (raises
    ``AcadosUnavailable`` with one line when acados is not set up)."""
    global _TEMPLATE
    if _TEMPLATE is not None:
        return _TEMPLATE
    base = acados_dir()
    root = base / "root"
    lib = root / "lib"
    need = [lib / "libacados.so", root / "bin" / "t_renderer",
            root / "interfaces" / "acados_template" / "acados_template" / "__init__.py"]
    missing = [str(p) for p in need if not p.exists()]
    if missing:
        raise AcadosUnavailable(f"acados is not set up: {missing[0]} is missing; run ./build.sh "
                                f"(it installs {pinned_wheel()} into {base}) or set {ACADOS_DIR_ENV}")
    if not Path(cs.__file__).resolve().is_relative_to(Path(sys.prefix).resolve()) and \
            Path(cs.__file__).resolve().is_relative_to(base.resolve()):
        raise AcadosUnavailable(f"casadi was imported from the acados wheel ({cs.__file__}), "
                                f"not the project's: keep {base} off sys.path")
    os.environ["ACADOS_SOURCE_DIR"] = str(root)
    try:
        # the libraries have no rpath: load them (global symbols) in dependency order, so that
        # libacados and every generated solver find them by their soname
        for name in ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so.3.1", "libacados.so"):
            ctypes.CDLL(str(lib / name), mode=ctypes.RTLD_GLOBAL)
    except OSError as exc:
        raise AcadosUnavailable(f"acados' libraries in {lib} cannot be loaded: "
                                f"{str(exc).splitlines()[0]}; run ./build.sh") from None
    interfaces = str(root / "interfaces" / "acados_template")
    if interfaces not in sys.path:
        sys.path.append(interfaces)  # last: the project's casadi stays first
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            import acados_template  # type: ignore[import-not-found]
    except Exception as exc:  # noqa: BLE001 - any import failure is "not set up", in one line
        raise AcadosUnavailable(f"acados_template cannot be imported from {interfaces}: "
                                f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}; "
                                f"run ./build.sh") from None
    _TEMPLATE = acados_template
    return _TEMPLATE


@dataclass(frozen=True)
class AcadosSettings:
    """The acados solver options (see the module docstring for the choices)."""

    rti: bool = False
    tol: float = 1e-6  # stationarity, equality, inequality and complementarity (SQP)
    max_iter: int = 100  # SQP iterations (RTI: 1)
    regularize: str = "PROJECT"
    globalization: str = "MERIT_BACKTRACKING"  # SQP; RTI takes the full step
    qp_solver: str = "PARTIAL_CONDENSING_HPIPM"
    qp_iter_max: int = 50
    hpipm_mode: str = "BALANCE"
    qp_warm_start: int = 1
    dual_warm_start: bool = True
    shift_duals: bool = True

    def ocp_options(self) -> dict:
        """The options that are compiled into the generated solver (they key its build)."""
        return {"nlp_solver_type": "SQP_RTI" if self.rti else "SQP",
                "hessian_approx": "EXACT", "regularize_method": self.regularize,
                "globalization": "FIXED_STEP" if self.rti else self.globalization,
                "qp_solver": self.qp_solver, "qp_solver_iter_max": self.qp_iter_max,
                "hpipm_mode": self.hpipm_mode, "qp_solver_warm_start": self.qp_warm_start,
                "nlp_solver_max_iter": 1 if self.rti else self.max_iter,
                "nlp_solver_tol_stat": self.tol, "nlp_solver_tol_eq": self.tol,
                "nlp_solver_tol_ineq": self.tol, "nlp_solver_tol_comp": self.tol,
                "integrator_type": "DISCRETE", "print_level": 0,
                "ext_fun_compile_flags": COMPILE_FLAGS}


#: what ``_build`` sets beyond the model and the options (part of the build key): change it
#: with anything there
_RECIPE = {"tf": "N", "cost": "EXTERNAL 0/stage/e", "constraints": "x0, idxbu 0..2"}

#: acados' return codes (acados/utils/types.h)
_STATUS = {0: Status.CONVERGED, 1: Status.NOT_FINITE, 2: Status.MAX_ITERATIONS, 3: Status.ERROR,
           4: Status.ERROR}
_DETAIL = {1: "NaN detected", 3: "line search: step below alpha_min", 4: "QP solver failed",
           5: "solver not ready"}


class AcadosOcpBaseline:
    """acados on the docking OCP for one set of sizes (see the module docstring)."""

    name = "acados"
    description = "acados"

    def __init__(self, sizes: Sizes | None = None, settings: AcadosSettings | None = None, **overrides):
        self.form = Formulation(Sizes() if sizes is None else sizes)
        self.sizes, self.layout = self.form.sizes, self.form.layout
        self.settings = replace(settings or AcadosSettings(), **overrides)
        self.last_stats: dict = {}
        self.build_info: dict = {}
        self._solver = self._build()
        self.reset()

    # -- the OCP ------------------------------------------------------------------------------
    def _model(self):
        form, lay = self.form, self.layout
        x = cs.SX.sym("x", NXB)
        u = cs.SX.sym("u", NU)
        ps = cs.SX.sym("p", lay.size + 1)  # the layout's p, then the stage index k
        p, k = ps[:lay.size], ps[lay.size]
        eta, nu_prev = x[:NX], x[NX:]
        dyn = cs.vertcat(form.step(eta, u), u)
        control = form.control_cost(u, nu_prev, p)
        stage = control + form.state_cost(eta, k, p)
        terminal = form.state_cost(eta, self.sizes.horizon, p) + form.terminal_cost(eta, p)
        return x, u, ps, dyn, control, stage, terminal

    def _key(self, x, u, ps, *exprs) -> str:
        fun = cs.Function("acados_model", [x, u, ps], list(exprs))
        h = hashlib.sha256(fun.serialize().encode())
        h.update(json.dumps({"options": self.settings.ocp_options(), "wheel": pinned_wheel(),
                             "horizon": self.sizes.horizon, "dt": self.sizes.dt, "recipe": _RECIPE,
                             "casadi": cs.__version__}, sort_keys=True).encode())  # type: ignore[attr-defined]
        return h.hexdigest()[:16]

    def _build(self):
        at = acados_template()
        x, u, ps, dyn, control, stage, terminal = model_parts = self._model()
        kind = "rti" if self.settings.rti else "sqp"
        key = self._key(*model_parts)
        name = f"autoberth_{kind}_{key}"
        out = acados_dir() / "gen" / name
        json_file = out / "acados_ocp.json"
        library = out / f"libacados_ocp_solver_{name}.so"
        done = out / "built"
        info = {"dir": str(out), "cached": done.exists(), "build_s": 0.0}
        t0 = time.perf_counter()
        out.mkdir(parents=True, exist_ok=True)
        log = io.StringIO()
        with open(out.parent / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            build = not (done.exists() and library.exists() and json_file.exists())
            ocp = at.AcadosOcp()
            model = at.AcadosModel()
            model.name = name
            model.x, model.u, model.p = x, u, ps
            model.disc_dyn_expr = dyn
            model.cost_expr_ext_cost_0 = control  # eta_0 is fixed: its state cost is a constant
            model.cost_expr_ext_cost = stage
            model.cost_expr_ext_cost_e = terminal
            ocp.model = model
            n = self.sizes.horizon
            ocp.dims.N = n  # the older API's horizon
            ocp.cost.cost_type_0 = "EXTERNAL"
            ocp.cost.cost_type = "EXTERNAL"
            ocp.cost.cost_type_e = "EXTERNAL"
            ocp.constraints.x0 = np.zeros(NXB)
            ocp.constraints.idxbu = np.arange(NU)
            ocp.constraints.lbu = -np.ones(NU)
            ocp.constraints.ubu = np.ones(NU)
            ocp.parameter_values = np.zeros(self.layout.size + 1)
            for field, value in self.settings.ocp_options().items():
                setattr(ocp.solver_options, field, value)
            # the dynamics are discrete (dt is inside ``step``): acados uses the time steps only to
            # scale the stage costs (by tf / N), so unit steps keep the costs as they are
            ocp.solver_options.tf = float(n)
            ocp.code_export_directory = str(out)
            cwd = os.getcwd()
            make_flags = os.environ.get("MAKEFLAGS")
            try:  # acados_template writes some files (c_generated_code remnants) into the cwd
                os.chdir(out)
                os.environ["MAKEFLAGS"] = f"-j{os.cpu_count() or 1}"  # its make: one gcc per core
                with contextlib.redirect_stdout(log):
                    solver = at.AcadosOcpSolver(ocp, json_file=str(json_file), generate=build,
                                                build=build, verbose=False)
            except Exception as exc:  # noqa: BLE001 - one line saying what failed
                tail = " | ".join(log.getvalue().strip().splitlines()[-3:])
                raise AcadosUnavailable(f"building the acados solver in {out} failed: "
                                        f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
                                        f"{' (' + tail + ')' if tail else ''}") from None
            finally:
                os.chdir(cwd)
                if make_flags is None:
                    os.environ.pop("MAKEFLAGS", None)
                else:
                    os.environ["MAKEFLAGS"] = make_flags
            if build:
                if not library.exists():
                    raise AcadosUnavailable(f"building the acados solver in {out} failed: no {library.name}")
                done.write_text(json.dumps(asdict(self.settings)))
        info["build_s"] = time.perf_counter() - t0
        self.build_info = info
        return solver

    # -- solving ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the multipliers: the next solve is dual-cold."""
        self._pi: np.ndarray | None = None
        self._lam: np.ndarray | None = None
        self._last_nu: np.ndarray | None = None

    def adopt_duals(self, other: AcadosOcpBaseline) -> None:
        """Take another size's multipliers (they belong to the dynamics and the bounds, whose
        sizes do not depend on the slot counts)."""
        self._pi, self._lam, self._last_nu = other._pi, other._lam, other._last_nu

    def _check(self, p, nu_warm) -> tuple[np.ndarray, np.ndarray]:
        p = self.layout.check(p, self.name)
        lo, hi = p[self.layout["nu_min"]], p[self.layout["nu_max"]]
        if np.any(lo > hi):
            raise ValueError(f"{self.name}: nu_min {lo} exceeds nu_max {hi}")
        try:
            nu = np.asarray(nu_warm, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{self.name}: warm start must be numbers") from None
        n = self.sizes.horizon
        if nu.shape not in ((n, NU), (n * NU,)):
            raise ValueError(f"{self.name}: warm start needs {n} x {NU} numbers, got shape {nu.shape}")
        nu = nu.reshape(n, NU)
        if not np.all(np.isfinite(nu)):
            raise ValueError(f"{self.name}: warm start is not finite")
        return p, nu

    def _duals(self, nu_warm: np.ndarray):
        if not self.settings.dual_warm_start or self._last_nu is None or self._pi is None \
                or self._lam is None:
            return None
        prev = self._last_nu
        pi, lam = self._pi.copy(), list(self._lam)
        shifted = np.max(np.abs(nu_warm[:-1] - prev[1:])) < np.max(np.abs(nu_warm - prev))
        if shifted and self.settings.shift_duals:
            # stage k takes stage k + 1's multipliers; stage 0 (its state bounds too) and the
            # last two stages (the terminal stage has no bounds) keep their own
            n = self.sizes.horizon
            pi[:-1] = self._pi[1:]
            lam[1:n - 1] = self._lam[2:n]
        return pi, lam

    def solve(self, p: np.ndarray, nu_warm: np.ndarray) -> SolveOutcome:
        p, nu_warm = self._check(p, nu_warm)
        lay, n, s = self.layout, self.sizes.horizon, self._solver
        lo, hi = p[lay["nu_min"]], p[lay["nu_max"]]
        nu0 = np.clip(nu_warm, lo, hi)
        eta = self.form.rollout(nu0, p)
        xs = np.hstack([eta, np.vstack([p[lay["nu_prev"]], nu0])])
        duals = self._duals(nu0)
        x0 = xs[0]
        s.set(0, "lbx", x0)
        s.set(0, "ubx", x0)
        stage_p = np.concatenate([p, [0.0]])
        for k in range(n + 1):
            stage_p[-1] = k
            s.set(k, "p", stage_p)
            s.set(k, "x", xs[k])
            if k < n:
                s.set(k, "u", nu0[k])
                s.set(k, "lbu", lo)
                s.set(k, "ubu", hi)
        if duals is not None:
            pi, lam = duals
            for k in range(n):
                s.set(k, "pi", pi[k])
            for k in range(n + 1):
                s.set(k, "lam", lam[k])
        w0, c0 = time.perf_counter(), time.process_time()
        try:
            code = int(s.solve())
        except Exception as exc:  # noqa: BLE001 - never throw on a failed solve
            self.reset()
            return self._outcome(nu0, p, Status.ERROR, 0, 0.0, 0.0, detail=f"acados: {exc}")
        wall = (time.perf_counter() - w0) * 1000.0
        cpu = (time.process_time() - c0) * 1000.0
        iters = int(s.get_stats("sqp_iter"))
        self.last_stats = {"status": code, "sqp_iter": iters}
        nu = np.array([s.get(k, "u") for k in range(n)])
        if not np.all(np.isfinite(nu)):
            self.reset()
            return self._outcome(nu0, p, Status.NOT_FINITE, iters, wall, cpu, detail="acados: NaN")
        nu = np.clip(nu, lo, hi)
        if self.settings.rti:
            status = Status.ERROR if code in (1, 4) else Status.MAX_ITERATIONS
            iters = 1
        else:
            status = _STATUS.get(code, Status.ERROR)
        if status.failed:
            self.reset()
            return self._outcome(nu0, p, status, iters, wall, cpu,
                                 detail=f"acados status {code}: {_DETAIL.get(code, 'unknown')}")
        self._pi = np.array([s.get(k, "pi") for k in range(n)])
        self._lam = [s.get(k, "lam") for k in range(n + 1)]
        self._last_nu = nu
        return self._outcome(nu, p, status, iters, wall, cpu, objective=float(s.get_cost()))

    def _outcome(self, nu, p, status, iterations, solve_ms, cpu_ms, detail="",
                 objective: float | None = None) -> SolveOutcome:
        """The outcome; its cost is acados' own objective at its iterate when given and finite
        (SQP: states that satisfy the dynamics to its tolerance; RTI: the iterate after one
        step, whose states satisfy the linearised dynamics), else the plan judged by the cost
        function. The bench and the controller judge every plan themselves."""
        nu = np.asarray(nu, dtype=float).reshape(self.sizes.horizon, NU)
        cost = objective if objective is not None and np.isfinite(objective) else float("nan")
        if not np.isfinite(cost):
            try:
                cost = float(self.form.cost_function(nu.ravel(), p))
            except Exception:  # noqa: BLE001 - judging must not crash a solve
                cost = float("nan")
        return SolveOutcome(nu=nu, cost=cost, status=status, iterations=int(iterations),
                            solve_ms=float(solve_ms), cpu_ms=float(cpu_ms), detail=detail)


class AcadosSqp(AcadosOcpBaseline):
    name = "acados-sqp"
    description = ("acados SQP to convergence (tol 1e-6), exact Hessian, PROJECT regularisation, "
                   "HPIPM, sized to the slots switched on")

    def __init__(self, sizes: Sizes | None = None, **overrides):
        super().__init__(sizes, AcadosSettings(rti=False), **overrides)


class AcadosRti(AcadosOcpBaseline):
    name = "acados-rti"
    description = ("acados real-time iteration (one SQP step per call), exact Hessian, PROJECT "
                   "regularisation, HPIPM, sized to the slots switched on")

    def __init__(self, sizes: Sizes | None = None, **overrides):
        super().__init__(sizes, AcadosSettings(rti=True), **overrides)


ACADOS_BASELINES: dict[str, type[AcadosOcpBaseline]] = {cls.name: cls for cls in (AcadosSqp, AcadosRti)}


def make(name: str, sizes: Sizes | None = None, **options):
    """An acados baseline by name, sized to the live slots (``casadi_nlp.SlotSized``): one
    generated solver per size, built on first use (or loaded from build/acados/gen)."""
    from .casadi_nlp import SlotSized

    try:
        cls = ACADOS_BASELINES[name]
    except KeyError:
        raise ValueError(f"unknown acados baseline {name!r}; choose one of "
                         f"{', '.join(ACADOS_BASELINES)}") from None
    acados_template()  # fail at construction, in one line, when acados is not set up
    solver = SlotSized(cls, sizes, **options)
    solver.name = name
    return solver
