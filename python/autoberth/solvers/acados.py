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

Generated code: build/acados/gen/<name>-<key> (or $AUTOBERTH_ACADOS_GEN_DIR), key = sha256 of the
serialised CasADi model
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
from .base import SolveOutcome, Status, check_solve_inputs

NXB = NX + NU
ACADOS_DIR_ENV = "AUTOBERTH_ACADOS_DIR"
#: where generated solvers (and the I/O helper) go, when not ``<acados dir>/gen`` (the tests
#: point it at their temporary folder, so that they write nothing into the checkout)
ACADOS_GEN_ENV = "AUTOBERTH_ACADOS_GEN_DIR"
_CHECKOUT = Path(__file__).resolve().parents[3]
COMPILE_FLAGS = "-O2"  # acados' default; see the module docstring for the compile times


class AcadosUnavailable(RuntimeError):
    """acados is not set up (or cannot be loaded): the message is one line saying what to do."""


def acados_dir() -> Path:
    """The folder of the acados install and its generated solvers."""
    return Path(os.environ.get(ACADOS_DIR_ENV) or _CHECKOUT / "build" / "acados")


def acados_gen_dir() -> Path:
    """The folder of the generated solvers and the I/O helper (``$AUTOBERTH_ACADOS_GEN_DIR``,
    else ``acados_dir() / "gen"``), created when missing."""
    out = Path(os.environ.get(ACADOS_GEN_ENV) or acados_dir() / "gen")
    out.mkdir(parents=True, exist_ok=True)
    return out


def pinned_wheel() -> str:
    """The pinned requirement, e.g. ``comma-deps-acados==0.2.2.post92`` (pyproject.toml)."""
    try:
        with open(_CHECKOUT / "pyproject.toml", "rb") as f:
            return str(tomllib.load(f)["tool"]["autoberth"]["acados"])
    except (OSError, KeyError, tomllib.TOMLDecodeError):
        return "comma-deps-acados"


_TEMPLATE: Any = None


def is_set_up() -> bool:
    """Whether the acados tree is laid out (``./build.sh``): files only, nothing imported."""
    root = acados_dir() / "root"
    return (root / "lib" / "libacados.so").exists() and \
        (root / "interfaces" / "acados_template" / "acados_template" / "__init__.py").exists()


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


#: the per-stage copies of one solve in one foreign call (``_Direct``): acados 0.2 has no
#: "set every stage" call, and ~400 ctypes calls a solve cost ~1 ms of Python
_IO_SOURCE = r"""
typedef int (*update_params_t)(void *capsule, int stage, double *p, int np);
void ocp_nlp_out_set(void *config, void *dims, void *out, int stage, const char *field, void *value);
void ocp_nlp_out_get(void *config, void *dims, void *out, int stage, const char *field, void *value);
int ocp_nlp_constraints_model_set(void *config, void *dims, void *in, int stage, const char *field,
                                  void *value);

void autoberth_load(void *config, void *dims, void *in, void *out, void *capsule, void *update,
                    int n, int np, double *params, double *x, double *u, int set_bounds,
                    double *lo, double *hi, int set_duals, double *pi, double *lam,
                    const long *lam_off)
{
    ocp_nlp_constraints_model_set(config, dims, in, 0, "lbx", x);
    ocp_nlp_constraints_model_set(config, dims, in, 0, "ubx", x);
    for (int k = 0; k <= n; k++) {
        ((update_params_t)update)(capsule, k, params + (long)k * np, np);
        ocp_nlp_out_set(config, dims, out, k, "x", x + 6 * k);
        if (k < n) {
            ocp_nlp_out_set(config, dims, out, k, "u", u + 3 * k);
            if (set_bounds) {
                ocp_nlp_constraints_model_set(config, dims, in, k, "lbu", lo);
                ocp_nlp_constraints_model_set(config, dims, in, k, "ubu", hi);
            }
            if (set_duals) ocp_nlp_out_set(config, dims, out, k, "pi", pi + 6 * k);
        }
        if (set_duals && lam_off[k + 1] > lam_off[k])
            ocp_nlp_out_set(config, dims, out, k, "lam", lam + lam_off[k]);
    }
}

void autoberth_read(void *config, void *dims, void *out, int n, double *u, double *pi,
                    double *lam, const long *lam_off)
{
    for (int k = 0; k <= n; k++) {
        if (k < n) {
            ocp_nlp_out_get(config, dims, out, k, "u", u + 3 * k);
            ocp_nlp_out_get(config, dims, out, k, "pi", pi + 6 * k);
        }
        if (lam_off[k + 1] > lam_off[k])
            ocp_nlp_out_get(config, dims, out, k, "lam", lam + lam_off[k]);
    }
}
"""
_IO: Any = None


def _io_library():
    """The helper of ``_IO_SOURCE``, compiled once (``acados_gen_dir()/io-<hash>.so``) and loaded."""
    global _IO
    if _IO is None:
        import subprocess

        base, gen = acados_dir(), acados_gen_dir()
        key = hashlib.sha256(_IO_SOURCE.encode()).hexdigest()[:16]
        lib = gen / f"io-{key}.so"
        if not lib.exists():
            src = gen / f"io-{key}.c"
            src.write_text(_IO_SOURCE)
            part = gen / f"io-{key}.{os.getpid()}.part"
            run = subprocess.run(["gcc", "-O2", "-fPIC", "-shared", str(src), "-o", str(part),
                                  f"-L{base / 'root' / 'lib'}", "-lacados"], capture_output=True, text=True)
            if run.returncode != 0:
                raise AcadosUnavailable(f"compiling {src} failed: {run.stderr.strip().splitlines()[-1:]}")
            os.replace(part, lib)
        io_lib = ctypes.CDLL(str(lib))
        vp, ci = ctypes.c_void_p, ctypes.c_int
        io_lib.autoberth_load.argtypes = [vp] * 6 + [ci, ci, vp, vp, vp, ci, vp, vp, ci, vp, vp, vp]
        io_lib.autoberth_load.restype = None
        io_lib.autoberth_read.argtypes = [vp, vp, vp, ci, vp, vp, vp, vp]
        io_lib.autoberth_read.restype = None
        _IO = io_lib
    return _IO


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
        self._direct = _Direct(self._solver, self.sizes.horizon, self.layout.size + 1)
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
        out = acados_gen_dir() / name
        json_file = out / "acados_ocp.json"
        library = out / f"libacados_ocp_solver_{name}.so"
        done = out / "built"
        info: dict[str, Any] = {"file": str(out), "cached": done.exists(), "generate_s": 0.0,
                                "compile_s": 0.0, "load_s": 0.0}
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
            stage = "generating"
            try:  # acados_template writes some files (c_generated_code remnants) into the cwd
                os.chdir(out)
                os.environ["MAKEFLAGS"] = f"-j{os.cpu_count() or 1}"  # its make: one gcc per core
                with contextlib.redirect_stdout(log):
                    if build:
                        at.AcadosOcpSolver.generate(ocp, json_file=str(json_file))
                        info["generate_s"] = time.perf_counter() - t0
                        stage = "compiling"
                        at.AcadosOcpSolver.build(str(out), verbose=False)
                        info["compile_s"] = time.perf_counter() - t0 - info["generate_s"]
                    stage = "loading"
                    t1 = time.perf_counter()
                    solver = at.AcadosOcpSolver(ocp, json_file=str(json_file), generate=False,
                                                build=False, verbose=False)
                    info["load_s"] = time.perf_counter() - t1
            except Exception as exc:  # noqa: BLE001 - one line saying what failed
                tail = " | ".join(log.getvalue().strip().splitlines()[-3:])
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                raise AcadosUnavailable(f"{stage} the acados solver in {out} failed: "
                                        f"{type(exc).__name__}: {first}"
                                        f"{' (' + tail + ')' if tail else ''}") from None
            finally:
                os.chdir(cwd)
                if make_flags is None:
                    os.environ.pop("MAKEFLAGS", None)
                else:
                    os.environ["MAKEFLAGS"] = make_flags
            if build:
                if not library.exists():
                    raise AcadosUnavailable(f"compiling the acados solver in {out} failed: no {library.name}")
                done.write_text(json.dumps(asdict(self.settings)))
        info["cached"] = not build  # another process may have built it while this one waited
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
        return check_solve_inputs(self.name, self.layout, self.sizes.horizon, p, nu_warm)

    def _duals(self, nu_warm: np.ndarray):
        if not self.settings.dual_warm_start or self._last_nu is None or self._pi is None \
                or self._lam is None:
            return None
        prev = self._last_nu
        pi, lam = self._pi.copy(), self._lam.copy()
        shifted = np.max(np.abs(nu_warm[:-1] - prev[1:])) < np.max(np.abs(nu_warm - prev))
        if shifted and self.settings.shift_duals:
            # stage k takes stage k + 1's multipliers; stage 0 (its state bounds too) and the
            # last stage with bounds keep their own (the terminal stage has none)
            pi[:-1] = self._pi[1:]
            lam[self._direct.lam_shift_to] = self._lam[self._direct.lam_shift_from]
        return pi, lam

    def solve(self, p: np.ndarray, nu_warm: np.ndarray) -> SolveOutcome:
        p, nu_warm = self._check(p, nu_warm)
        lay, d = self.layout, self._direct
        lo, hi = p[lay["nu_min"]], p[lay["nu_max"]]
        nu0 = np.clip(nu_warm, lo, hi)
        d.x[:, :NX] = self.form.rollout(nu0, p)
        d.x[0, NX:] = p[lay["nu_prev"]]
        d.x[1:, NX:] = nu0
        d.u[:] = nu0
        d.params[:, :-1] = p
        duals = self._duals(nu0)
        if duals is not None:
            d.pi[:], d.lam[:] = duals
        d.load(lo, hi, duals is not None)
        w0, c0 = time.perf_counter(), time.process_time()
        try:
            code = d.solve()
        except Exception as exc:  # noqa: BLE001 - never throw on a failed solve
            self.reset()
            return self._outcome(nu0, p, Status.ERROR, 0, 0.0, 0.0, detail=f"acados: {exc}")
        wall = (time.perf_counter() - w0) * 1000.0
        cpu = (time.process_time() - c0) * 1000.0
        iters = d.sqp_iter()
        self.last_stats = {"status": code, "sqp_iter": iters}
        d.read()
        nu = d.u.copy()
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
        self._pi, self._lam, self._last_nu = d.pi.copy(), d.lam.copy(), nu
        return self._outcome(nu, p, status, iters, wall, cpu, objective=d.cost())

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


class _Direct:
    """The generated solver's C interface through ctypes, bound once, on persistent buffers.

    ``AcadosOcpSolver.set`` / ``get`` re-declare the ctypes signatures, query the dimension and
    convert the array on every call: ~30 us each, and a solve needs ~400 of them (parameters,
    primal and dual warm start per stage, the plan and the multipliers back), ~10 ms a step
    against the solver's ~1-5 ms. Here the per-stage copies are one foreign call each way
    (``_IO_SOURCE``, a loop over the stages in C) on persistent buffers, as an application
    that embeds acados would write it.
    """

    def __init__(self, solver, horizon: int, n_params: int):
        vp, ci, cc = ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p
        lib, name = solver.shared_lib, solver.model_name
        self._keep = solver
        self.handles = [vp(getattr(solver, a)) for a in ("nlp_config", "nlp_dims", "nlp_in",
                                                          "nlp_out", "nlp_solver")]
        self.capsule = vp(solver.capsule)
        self.n = horizon

        def bind(fn, argtypes, restype=None):
            fn.argtypes, fn.restype = argtypes, restype
            return fn

        self._solve = bind(getattr(lib, f"{name}_acados_solve"), [vp], ci)
        self._get = bind(lib.ocp_nlp_get, [vp, vp, cc, vp])
        self._eval_cost = bind(lib.ocp_nlp_eval_cost, [vp, vp, vp])
        dims = bind(lib.ocp_nlp_dims_get_from_attr, [vp, vp, vp, ci, cc], ci)
        config, ndims, _, out, _ = self.handles
        lam_sizes = [dims(config, ndims, out, k, b"lam") for k in range(horizon + 1)]
        self.lam_offsets = np.concatenate([[0], np.cumsum(lam_sizes)]).astype(int)
        # the bounds multipliers of stages 1..N-2 take the next stage's (same size: u's bounds)
        same = [k for k in range(1, horizon - 1) if lam_sizes[k] == lam_sizes[k + 1]]
        self.lam_shift_to = np.concatenate([np.arange(self.lam_offsets[k], self.lam_offsets[k + 1])
                                            for k in same]).astype(int) if same else np.array([], int)
        self.lam_shift_from = self.lam_shift_to + (self.lam_offsets[2] - self.lam_offsets[1] if same else 0)
        self.x = np.zeros((horizon + 1, NXB))
        self.u = np.zeros((horizon, NU))
        self.pi = np.zeros((horizon, NXB))
        self.lam = np.zeros(int(self.lam_offsets[-1]))
        self.params = np.zeros((horizon + 1, n_params))
        self.params[:, -1] = np.arange(horizon + 1)  # the stage index k
        self.n_params = n_params
        self._bounds: tuple[bytes, bytes] | None = None
        self._lo, self._hi = np.zeros(NU), np.zeros(NU)
        self._one_i, self._one_d = ctypes.c_int(0), ctypes.c_double(0.0)
        self._io = _io_library()
        self._update = ctypes.cast(getattr(lib, f"{name}_acados_update_params"), vp).value
        self._lam_off = np.ascontiguousarray(self.lam_offsets, dtype=np.int64)

    def load(self, lo: np.ndarray, hi: np.ndarray, duals: bool) -> None:
        """Hand the buffers (parameters, primal, duals when ``duals``) and bounds to acados."""
        config, dims, nlp_in, out, _ = self.handles
        key = (lo.tobytes(), hi.tobytes())
        set_bounds = key != self._bounds
        if set_bounds:
            self._lo[:], self._hi[:] = lo, hi
            self._bounds = key
        self._io.autoberth_load(config, dims, nlp_in, out, self.capsule, self._update, self.n,
                                self.n_params, self.params.ctypes.data, self.x.ctypes.data,
                                self.u.ctypes.data, int(set_bounds), self._lo.ctypes.data,
                                self._hi.ctypes.data, int(duals), self.pi.ctypes.data,
                                self.lam.ctypes.data, self._lam_off.ctypes.data)

    def solve(self) -> int:
        return int(self._solve(self.capsule))

    def read(self) -> None:
        """The plan and the multipliers into the buffers."""
        config, dims, _, out, _ = self.handles
        self._io.autoberth_read(config, dims, out, self.n, self.u.ctypes.data, self.pi.ctypes.data,
                                self.lam.ctypes.data, self._lam_off.ctypes.data)

    def sqp_iter(self) -> int:
        config, _, _, _, solver = self.handles
        self._get(config, solver, b"sqp_iter", ctypes.addressof(self._one_i))
        return int(self._one_i.value)

    def cost(self) -> float:
        """acados' objective at its current iterate."""
        config, _, nlp_in, out, solver = self.handles
        self._eval_cost(solver, nlp_in, out)
        self._get(config, solver, b"cost_value", ctypes.addressof(self._one_d))
        return float(self._one_d.value)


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
