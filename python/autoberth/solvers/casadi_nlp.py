"""CasADi baselines for the docking OCP: IPOPT (single and multiple shooting) and fatrop.

Every baseline builds its NLP once, in the constructor, with the parameter vector p of
``ParamLayout`` as the NLP parameter, and reuses it on every call. All costs come from the pieces
of ``ocp.Formulation``; the reported cost is always the common judge
``Formulation.cost_function(U, p)`` at the returned plan, whatever the solver thinks its own
objective is.

- ``ipopt-ss``: decision U (3N), box bounds from p, cost ``single_shooting_cost``.
- ``ipopt-ms``: multiple shooting over the augmented state xbar_k = (eta_k, nu_{k-1}), so that
  every stage's cost depends on (xbar_k, u_k) only (the acceleration term couples nu_k and
  nu_{k-1}). This is IPOPT's fair best case.
- ``fatrop``: the same multiple-shooting transcription through fatrop's structure detection.

Both IPOPTs are warm-started primal (the caller's plan; for multiple shooting also the states of
its rollout) and dual (the multipliers of the previous call, kept in the solver object).

Bad input (p or the warm start of the wrong shape, or not finite, or nu_min > nu_max) raises
``ValueError`` naming the problem: it is a caller bug, and a NaN would otherwise only surface as
an IPOPT "Invalid_Number_Detected" deep inside the solve. A failure inside the solver never
raises: the solve returns status "error" with the warm start as the plan and the judged cost of
that plan.

Measured settings (default sizes, N = 40; the realistic problem of tests/test_baselines.py; 20
closed-loop MPC steps, each warm-started from the shifted previous plan; median iterations and
median wall ms of the nlpsol call, one thread, on a 2-core machine that other jobs share: a
repeat moves the times by a few ms, the iteration counts are the robust figure):

==============================================  =====  =======  ==========================
setting                                         its    ms       note
==============================================  =====  =======  ==========================
ipopt-ms, dual warm, adaptive mu, mu_init 1e-3  4      30-34    chosen
ipopt-ms, same, mu_init 1e-4                    4      ~34
ipopt-ms, same, multipliers not shifted         4.5    ~32
ipopt-ms, dual warm, monotone mu, mu_init 1e-3  5      ~33
ipopt-ms, dual warm, monotone mu, mu_init 1e-1  7      ~45      IPOPT's defaults
ipopt-ms, primal warm only, adaptive mu         5      ~33
ipopt-ms, limited-memory Hessian                155    ~1000    L-BFGS stalls on hinges
ipopt-ss, dual warm, adaptive mu                5      ~234     chosen
ipopt-ss, primal warm only, adaptive mu         5      ~236
ipopt-ss, limited-memory Hessian                228    ~1700
fatrop, mu_init 1e-2                            6      ~28      chosen
fatrop, mu_init 1e-1 (fatrop's default)         7      ~32
fatrop, mu_init 1e-3                            6      ~28
==============================================  =====  =======  ==========================

The cold first solve (cruise warm start): ipopt-ms 18 iterations / ~120 ms (33 with monotone
mu), fatrop 20 / ~105 ms, ipopt-ss 14 / ~670 ms. Construction: ipopt-ms ~2.5 s, fatrop ~2 s,
ipopt-ss ~16-20 s (its expanded dense Hessian is 12.6 M SX instructions).

Most of the time is function evaluation in CasADi's SX virtual machine (ipopt-ms: ~2.8 ms per
Hessian, ~0.8 ms per gradient; every slot is evaluated, switched on or not, because p is
symbolic). Warm-start pushes of 1e-6, 1e-8 or 1e-9 measured the same; 1e-8 is kept.

Compiled (``ipopt-ms-jit``, ``fatrop-jit``; ``jit=True``): the sized NLP is handed to the solver
unexpanded (MX: each ``ocp`` piece and its derivatives once, called N times), every function
the solver creates from it (f, g, grad f, jac g, the Lagrangian Hessian, the final multiplier
gradient) is written to one C file by ``generate_dependencies``, compiled with ``gcc -O3
-march=native -fPIC -shared`` (``JIT_FLAGS``: the CPU's own instructions, as PANOC's extension
is built; on 300 Krossholmen steps -march=native took the median from 5.4 to 4.7 ms (IPOPT-MS)
and 4.7 to 3.9 ms (fatrop) against -O2 alone, -O3 over -O2 within 2 %) and loaded
(``nlpsol(name, plugin, "x.so")``). The library is cached in the per-user cache folder
(``$XDG_CACHE_HOME/autoberth/jit``, else ``~/.cache/autoberth/jit``; ``AUTOBERTH_JIT_DIR``
overrides) under the sha256 of the C, the compiler and the flags: the same
formulation and size always give the same file, compiled once per machine. casadi's own
``jit`` option has no disk cache (it recompiles in every process). Measured (``autoberth bench
scenarios/small.toml scenarios/krossholmen.toml``, 1,376 paired steps, 2 shared cores): one size
is 1.5-2.2 MB of C and ~20-35 s of gcc for one solver; the run meets 6 sizes, so the first run
compiles 12 libraries (~5.7 min: 7m47s against 2m03s for the same run from the cache); from the
cache a size builds in 0.2-0.5 s (probe nlpsol, C generation and hash, dlopen), against
0.6-2.7 s for the SX-VM baselines. Per evaluation the compiled Hessian is ~3.7x and the gradient
~4x faster than the SX VM; per step the whole call is 1.9x (IPOPT-MS) and 2.6x (fatrop) faster
(median of per-step ratios; the rest is MUMPS / fatrop's own linear algebra and Python), with
the same iterations on every step and the same cost to 2e-14 relative. Compiling the expanded SX
instead is out of reach: 7 MB of straight-line C for the sized Hessian alone, gcc -O2 needed
55 s for f and 141 s (2 GB) for its gradient.
"""
from __future__ import annotations

import hashlib
import os
import shlex
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi as cs
import numpy as np

from ..ocp import BOUNDARY, MOVING, NU, NX, STATIC, Formulation, ParamLayout, Sizes
from .base import SolveOutcome, Status, check_solve_inputs

NXB = NX + NU  # augmented state xbar = (eta, nu_prev)

# IPOPT return_status -> SolveOutcome.status. "Solved_To_Acceptable_Level" means IPOPT met its
# acceptable_* tolerances for acceptable_iter (15) consecutive iterations: a usable optimum.
_IPOPT_STATUS = {
    "Solve_Succeeded": Status.CONVERGED,
    "Solved_To_Acceptable_Level": Status.CONVERGED,
    "Feasible_Point_Found": Status.CONVERGED,
    "Maximum_Iterations_Exceeded": Status.MAX_ITERATIONS,
    "Maximum_CpuTime_Exceeded": Status.MAX_DURATION,
    "Maximum_WallTime_Exceeded": Status.MAX_DURATION,
    "Infeasible_Problem_Detected": Status.INFEASIBLE,
}


def _ipopt_status(stats: dict) -> Status:
    # everything else (Restoration_Failed, Invalid_Number_Detected, Error_In_Step_Computation,
    # Search_Direction_Becomes_Too_Small, ...) is an "error"
    return _IPOPT_STATUS.get(str(stats.get("return_status", "")), Status.ERROR)


def _fatrop_status(stats: dict) -> Status:
    # casadi passes fatrop's IpSolverReturnFlag through as return_status (fatrop/ip_algorithm/
    # ip_algorithm.hpp): 0 Success, 1 MaxIterExceeded, 2 StopAtAcceptablePoint,
    # 3 LocalInfeasibility, 4 LineSearchFailed, 5 ErrorInStepComputation, 6 Unknown; -1 is an
    # exception inside fatrop.
    flag = stats.get("return_status", -1)
    if stats.get("success") or flag in (0, 2):
        return Status.CONVERGED
    return {1: Status.MAX_ITERATIONS, 3: Status.INFEASIBLE}.get(flag, Status.ERROR)


def _check_options(who: str, *, tol, max_iter, mu_init, push=1e-8, options=None) -> None:
    """Constructor settings: positive finite numbers, a positive integer, a dict or None."""
    for name, value in (("tol", tol), ("mu_init", mu_init), ("push", push)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not (np.isfinite(value) and value > 0):
            raise ValueError(f"{who}: {name} must be a positive finite number, got {value!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ValueError(f"{who}: max_iter must be a positive integer, got {max_iter!r}")
    if options is not None and not isinstance(options, dict):
        raise ValueError(f"{who}: solver options must be a dict, got {type(options).__name__}")


#: where compiled NLP libraries are cached: a per-user cache folder, never inside a checkout or
#: an installed package (``AUTOBERTH_JIT_DIR`` overrides)
JIT_DIR = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "autoberth" / "jit"
JIT_DIR_ENV = "AUTOBERTH_JIT_DIR"
JIT_CC_ENV = "AUTOBERTH_JIT_CC"  # the C compiler command (default gcc)
JIT_FLAGS = ("-O3", "-march=native", "-fPIC", "-shared")
_JIT_SOURCE = "autoberth_nlp.c"  # fixed: the file name is the C symbols' prefix


def jit_dir() -> Path:
    return Path(os.environ.get(JIT_DIR_ENV) or JIT_DIR)


def _jit_compiler() -> list[str]:
    return shlex.split(os.environ.get(JIT_CC_ENV) or "gcc")


def jit_library(plugin: str, nlp: dict, options: dict) -> tuple[Path, dict]:
    """The NLP's functions, compiled to C and cached on disk: (path of the .so, timings).

    The NLP is handed to ``plugin`` unexpanded (MX: each ``ocp`` piece and its derivatives
    appear once in the C, called N times; the expanded SX graph would be 7 MB of straight-line
    C that gcc -O2 needs many minutes for), and every function the solver creates for itself
    (objective, constraints, their derivatives as it requests them, the final multiplier
    gradient) is written to one C file by ``generate_dependencies``. Its name is the sha256 of
    that C, the compiler command and the flags: the same formulation and sizes give the same
    file, compiled once, and any change to either compiles a new one. A compile goes to a
    temporary name and is renamed into place, so concurrent builders never see half a file.
    casadi writes the C into the working directory only, so this changes it for the ~0.2 s of
    the generation: build compiled baselines from one thread.
    """
    t0 = time.perf_counter()
    probe = cs.nlpsol("autoberth_jit_probe", plugin, nlp,
                      dict(options, expand=False, print_time=False))
    cc = _jit_compiler()
    with tempfile.TemporaryDirectory(prefix="autoberth-jit-") as tmp:
        src = Path(tmp) / _JIT_SOURCE
        cwd = os.getcwd()
        try:  # generate_dependencies writes into the working directory
            os.chdir(tmp)
            probe.generate_dependencies(_JIT_SOURCE)
        finally:
            os.chdir(cwd)
        code = src.read_bytes()
        key = hashlib.sha256(code + b"\0" + " ".join([*cc, *JIT_FLAGS]).encode()).hexdigest()
        out = jit_dir() / f"{plugin}-{key[:32]}.so"
        info = {"file": str(out), "cached": out.exists(), "generate_s": time.perf_counter() - t0,
                "compile_s": 0.0, "c_kib": len(code) / 1024}
        if not info["cached"]:
            out.parent.mkdir(parents=True, exist_ok=True)
            fd, part = tempfile.mkstemp(prefix=out.stem + ".", suffix=".part", dir=out.parent)
            os.close(fd)
            t1 = time.perf_counter()
            try:
                run = subprocess.run([*cc, *JIT_FLAGS, str(src), "-o", part, "-lm"],
                                     capture_output=True, text=True)
                if run.returncode != 0:
                    raise RuntimeError(f"compiling the {plugin} NLP failed ({' '.join(cc)}, "
                                       f"set {JIT_CC_ENV} to change the compiler):\n"
                                       f"{run.stderr[-2000:]}")
                os.replace(part, out)
            finally:
                if os.path.exists(part):
                    os.unlink(part)
            info["compile_s"] = time.perf_counter() - t1
    return out, info


class _CasadiBaseline:
    """Shared input checks, judging and timing."""

    name = "casadi"
    description: str  # one line, per baseline

    def __init__(self, sizes: Sizes | None):
        self.form = Formulation(Sizes() if sizes is None else sizes)
        self.sizes = self.form.sizes
        self.layout = self.form.layout
        self._judge = self.form.cost_function
        self.last_stats: dict = {}  # the solver's stats() of the last solve, for diagnosis

    def _check(self, p, nu_warm) -> tuple[np.ndarray, np.ndarray]:
        return check_solve_inputs(self.name, self.layout, self.sizes.horizon, p, nu_warm)

    def _box(self, p) -> tuple[np.ndarray, np.ndarray]:
        return p[self.layout["nu_min"]], p[self.layout["nu_max"]]

    def _cost(self, nu: np.ndarray, p: np.ndarray) -> float:
        try:
            return float(self._judge(nu.ravel(), p))
        except Exception:  # noqa: BLE001 - judging must not crash a solve either
            return float("nan")

    def _outcome(self, nu, p, status, iterations, solve_ms, cpu_ms, objective=None) -> SolveOutcome:
        """The outcome; its cost is the NLP's own objective at the solution when given and
        finite (multiple shooting: the single-shooting cost at states that satisfy the
        dynamics to the solver's tolerance), else the plan judged by the cost function. The
        bench judges every plan itself, outside the timed call."""
        nu = np.asarray(nu, dtype=float).reshape(self.sizes.horizon, NU)
        cost = float(objective) if objective is not None and np.isfinite(objective) else self._cost(nu, p)
        return SolveOutcome(nu=nu, cost=cost, status=status,
                            iterations=int(iterations), solve_ms=float(solve_ms),
                            cpu_ms=float(cpu_ms))

    def _failed(self, nu_warm, p) -> SolveOutcome:
        return self._outcome(nu_warm, p, Status.ERROR, 0, 0.0, 0.0)

    @staticmethod
    def _timed(solver, args: dict):
        """Run the nlpsol call alone under the wall and process-CPU clocks (ms)."""
        w0, c0 = time.perf_counter(), time.process_time()
        res = solver(**args)
        wall = (time.perf_counter() - w0) * 1000.0
        cpu = (time.process_time() - c0) * 1000.0
        return res, wall, cpu

    def solve(self, p: np.ndarray, nu_warm: np.ndarray) -> SolveOutcome:
        raise NotImplementedError  # each baseline solves its own NLP


class _WarmIpopt(_CasadiBaseline):
    """IPOPT with a dual warm start, for single and multiple shooting.

    Two IPOPT instances share one NLP and its derivative functions (built once):
    - a cold one for the first call and after a failed solve, when there are no multipliers:
      ``mu_strategy adaptive`` (from the cruise warm start of the test problem: 18 iterations
      against 33 with the default monotone mu; it also found the best optimum from every bad
      start we tried, where monotone mu ended in local minima 24 and 63 times worse);
    - a warm one that takes lam_x0 / lam_g0 of the previous converged solve, with
      ``warm_start_init_point yes``, ``mu_init 1e-3`` (the warm iterate is already near the
      central path of a small mu; 1e-4 and 1e-5 measured the same with adaptive mu, monotone mu
      from 1e-1 costs three more iterations), ``mu_strategy adaptive`` (4 iterations against 5
      with monotone mu) and all warm-start pushes / fractions at 1e-8, which keep the warm
      iterate where it was.
    The multipliers are shifted one stage when the warm plan is the previous plan shifted (the
    caller's MPC shift), kept as they are when it is the previous plan itself.

    ``tol`` 1e-6 (IPOPT's default is 1e-8) on the scaled KKT error: the three baselines then
    agree on the cost to ~1e-12 relative here, and a tighter tol only adds iterations. The
    Hessian is exact: limited-memory takes 30-50x more iterations on the squared-hinge terms.
    """

    stage_x = NU  # decision variables per stage, for shifting lam_x
    stage_g = 0  # constraints per stage, for shifting lam_g
    # the last converged solve's multipliers and plan (None after reset: the next solve is cold)
    _lam_x: np.ndarray | None
    _lam_g: np.ndarray | None
    _last_nu: np.ndarray | None

    def _make_ipopt(self, nlp: dict, *, tol: float, max_iter: int, mu_init: float, push: float,
                    dual_warm_start: bool, shift_duals: bool, ipopt: dict | None,
                    jit: bool = False) -> None:
        _check_options(self.name, tol=tol, max_iter=max_iter, mu_init=mu_init, push=push,
                       options=ipopt)
        base: dict[str, Any] = {"print_level": 0, "sb": "yes", "tol": tol, "max_iter": max_iter,
                                "mu_strategy": "adaptive", "hessian_approximation": "exact"}
        base.update(ipopt or {})
        common: dict[str, Any] = {"expand": True, "print_time": False}
        source: dict | str = nlp
        if jit:  # the same NLP's functions, compiled (see jit_library)
            lib, self.jit_info = jit_library("ipopt", nlp, {"ipopt": base})
            source, common = str(lib), {"print_time": False}
            t0 = time.perf_counter()
        tag = self.name.replace("-", "_")
        self._cold = cs.nlpsol(f"{tag}_cold", "ipopt", source, dict(common, ipopt=base))
        self._warm = None
        if dual_warm_start:
            warm = dict(base, warm_start_init_point="yes", mu_init=mu_init,
                        warm_start_bound_push=push, warm_start_bound_frac=push,
                        warm_start_slack_bound_push=push, warm_start_slack_bound_frac=push,
                        warm_start_mult_bound_push=push)
            warm.update(ipopt or {})
            # reuse the cold instance's expanded derivatives: building them is most of the
            # construction time (the single-shooting Hessian takes ~20 s)
            shared = {"grad_f": self._cold.get_function("nlp_grad_f"),
                      "hess_lag": self._cold.get_function("nlp_hess_l")}
            if nlp.get("g") is not None and nlp["g"].numel() > 0:
                shared["jac_g"] = self._cold.get_function("nlp_jac_g")
            self._warm = cs.nlpsol(f"{tag}_warm", "ipopt", source,
                                   dict(common, ipopt=warm, **shared))
        if jit:
            self.jit_info["load_s"] = time.perf_counter() - t0
        self.shift_duals = shift_duals
        self.reset()

    def reset(self) -> None:
        """Forget the multipliers: the next solve is cold."""
        self._lam_x = self._lam_g = self._last_nu = None

    def _duals(self, nu_warm: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The previous multipliers, aligned with the warm plan, or None for a cold solve."""
        if self._warm is None or self._last_nu is None or self._lam_x is None or self._lam_g is None:
            return None
        prev = self._last_nu
        shifted = np.max(np.abs(nu_warm[:-1] - prev[1:])) < np.max(np.abs(nu_warm - prev))
        lam_x, lam_g = self._lam_x.copy(), self._lam_g.copy()
        if shifted and self.shift_duals:
            sx, sg, n = self.stage_x, self.stage_g, self.sizes.horizon
            # stage k takes the multipliers of stage k + 1; the last stage keeps its own
            lam_x[: sx * (n - 1)] = self._lam_x[sx: sx * n]
            if sg:
                lam_g[: sg * (n - 1)] = self._lam_g[sg: sg * n]
        return lam_x, lam_g

    def _run(self, p, nu_warm, args: dict, plan) -> SolveOutcome:
        """Solve with args (x0, bounds), warm duals when available; plan(x) -> (N, 3)."""
        duals = self._duals(nu_warm)
        solver = self._cold
        if duals is not None and self._warm is not None:
            args = dict(args, lam_x0=duals[0], lam_g0=duals[1])
            solver = self._warm
        try:
            res, wall, cpu = self._timed(solver, args)
            stats = self.last_stats = solver.stats()
        except Exception:  # noqa: BLE001 - never throw on a failed solve
            self.reset()
            return self._failed(nu_warm, p)
        lo, hi = self._box(p)
        nu = np.clip(plan(np.asarray(res["x"]).ravel()), lo, hi)
        status = _ipopt_status(stats)
        if not np.all(np.isfinite(nu)):
            self.reset()
            return self._outcome(nu_warm, p, Status.ERROR, stats.get("iter_count", 0), wall, cpu)
        if status is Status.CONVERGED:
            self._lam_x = np.asarray(res["lam_x"]).ravel()
            self._lam_g = np.asarray(res["lam_g"]).ravel()
            self._last_nu = nu
        else:
            self.reset()
        objective = float(res["f"]) if status is Status.CONVERGED else None
        return self._outcome(nu, p, status, stats.get("iter_count", 0), wall, cpu, objective)


# ------------------------------------------------------------------------------------------
# Single shooting
# ------------------------------------------------------------------------------------------

class IpoptSingleShooting(_WarmIpopt):
    """IPOPT on min_U J(U, p) s.t. nu_min <= nu_k <= nu_max (bounds as lbx / ubx from p).

    The rolled-out cost has a dense 3N x 3N Hessian whose expanded SX graph is large (12.6 M
    instructions at N = 40, ~20 s to build, ~40 ms per evaluation), but IPOPT needs only a few
    iterations with it; limited-memory needs hundreds.
    """

    name = "ipopt-ss"
    description = "IPOPT, single shooting, exact Hessian"
    stage_x, stage_g = NU, 0

    def __init__(self, sizes: Sizes | None = None, *, tol: float = 1e-6, max_iter: int = 500,
                 mu_init: float = 1e-3, push: float = 1e-8, dual_warm_start: bool = True,
                 shift_duals: bool = True, ipopt: dict | None = None):
        super().__init__(sizes)
        u = cs.MX.sym("u", self.sizes.n_decision)
        p = cs.MX.sym("p", self.layout.size)
        nlp = {"x": u, "p": p, "f": self.form.single_shooting_cost(u, p)}
        self._make_ipopt(nlp, tol=tol, max_iter=max_iter, mu_init=mu_init, push=push,
                         dual_warm_start=dual_warm_start, shift_duals=shift_duals, ipopt=ipopt)

    def solve(self, p: np.ndarray, nu_warm: np.ndarray) -> SolveOutcome:
        p, nu_warm = self._check(p, nu_warm)
        lo, hi = self.form.bounds(*self._box(p))
        nu0 = np.clip(nu_warm.ravel(), lo, hi).reshape(nu_warm.shape)
        args = dict(x0=nu0.ravel(), p=p, lbx=lo, ubx=hi)
        return self._run(p, nu0, args, lambda x: x.reshape(-1, NU))


# ------------------------------------------------------------------------------------------
# Multiple shooting
# ------------------------------------------------------------------------------------------

class _Stagewise:
    """The stage-wise transcription shared by IPOPT-MS and fatrop.

    w = (xbar_0, u_0, xbar_1, u_1, ..., xbar_{N-1}, u_{N-1}, xbar_N), xbar_k = (eta_k, nu_{k-1});
    g = (xbar_{k+1} - (step(eta_k, u_k), u_k))_{k=0..N-1}, all = 0, in stage order (the form
    x_{k+1} - F(x_k, u_k) fatrop's structure detection needs);
    xbar_0 = (eta0, nu_prev) is fixed through lbx = ubx (IPOPT makes it a parameter, fatrop an
    initial-stage equality);
    J = sum_{k<N} control_cost(u_k, xbar_k[3:6]) + sum_{k=1..N} state_cost(eta_k, k)
        + terminal_cost(eta_N): the single-shooting J at the rolled-out states, and every term
    depends on one stage only, so the Lagrangian Hessian is block diagonal.
    """

    STAGE = NXB + NU  # variables per stage (xbar_k, u_k)

    def __init__(self, form: Formulation):
        self.form = form
        lay, n = form.layout, form.sizes.horizon
        self.layout, self.horizon = lay, n
        self.n_w = self.STAGE * n + NXB
        self.n_g = NXB * n
        self.x_idx = np.array([[self.STAGE * k + i for i in range(NXB)] for k in range(n + 1)])
        self.u_idx = np.array([[self.STAGE * k + NXB + i for i in range(NU)] for k in range(n)])

    def nlp(self) -> dict:
        form, n = self.form, self.horizon
        p = cs.MX.sym("p", self.layout.size)
        xs = [cs.MX.sym(f"x{k}", NXB) for k in range(n + 1)]
        us = [cs.MX.sym(f"u{k}", NU) for k in range(n)]
        w, g = [], []
        f: cs.MX | float = 0
        for k in range(n):
            x, u = xs[k], us[k]
            w += [x, u]
            f += form.control_cost(u, x[NX:], p)
            if k > 0:
                f += form.state_cost(x[:NX], k, p)
            g.append(xs[k + 1] - cs.vertcat(form.step(x[:NX], u), u))
        w.append(xs[n])
        f += form.state_cost(xs[n][:NX], n, p) + form.terminal_cost(xs[n][:NX], p)
        return {"x": cs.vertcat(*w), "p": p, "f": f, "g": cs.vertcat(*g)}

    def bounds(self, p) -> tuple[np.ndarray, np.ndarray]:
        lay = self.layout
        lbw = np.full(self.n_w, -np.inf)
        ubw = np.full(self.n_w, np.inf)
        lbw[self.u_idx] = p[lay["nu_min"]]
        ubw[self.u_idx] = p[lay["nu_max"]]
        x0 = np.concatenate([p[lay["eta0"]], p[lay["nu_prev"]]])
        lbw[self.x_idx[0]] = x0
        ubw[self.x_idx[0]] = x0
        return lbw, ubw

    def primal(self, p, nu) -> np.ndarray:
        """w from a plan: its controls and the states of its rollout from eta0."""
        eta = self.form.rollout(nu, p)
        nu_prev = np.vstack([p[self.layout["nu_prev"]], nu])
        w = np.empty(self.n_w)
        w[self.u_idx] = nu
        w[self.x_idx] = np.hstack([eta, nu_prev])
        return w

    def plan(self, w) -> np.ndarray:
        return np.asarray(w).ravel()[self.u_idx]


class IpoptMultipleShooting(_WarmIpopt):
    """IPOPT on the multiple-shooting NLP, warm-started primal (rollout) and dual.

    ``jit=True``: the NLP's functions compiled to C and loaded (``jit_library``), the same
    iterations otherwise.
    """

    name = "ipopt-ms"
    description = "IPOPT, multiple shooting, warm-started primal and dual"
    stage_x, stage_g = _Stagewise.STAGE, NXB

    def __init__(self, sizes: Sizes | None = None, *, tol: float = 1e-6, max_iter: int = 500,
                 mu_init: float = 1e-3, push: float = 1e-8, dual_warm_start: bool = True,
                 shift_duals: bool = True, ipopt: dict | None = None, jit: bool = False):
        super().__init__(sizes)
        self.tx = _Stagewise(self.form)
        self._make_ipopt(self.tx.nlp(), tol=tol, max_iter=max_iter, mu_init=mu_init, push=push,
                         dual_warm_start=dual_warm_start, shift_duals=shift_duals, ipopt=ipopt,
                         jit=jit)

    def solve(self, p: np.ndarray, nu_warm: np.ndarray) -> SolveOutcome:
        p, nu_warm = self._check(p, nu_warm)
        nu0 = np.clip(nu_warm, *self._box(p))
        lbw, ubw = self.tx.bounds(p)
        args = dict(x0=self.tx.primal(p, nu0), p=p, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0)
        return self._run(p, nu0, args, self.tx.plan)


class FatropMultipleShooting(_CasadiBaseline):
    """fatrop on the multiple-shooting NLP, structure detected automatically.

    The warm start is primal only: casadi 3.8's fatrop interface creates a new fatrop solver on
    every call and reads only x0 (never lam_x0 / lam_g0), and fatrop has no
    warm_start_init_point option. ``mu_init`` 1e-2 (fatrop's default is 1e-1) saves one
    iteration of the warm-started solves (7 -> 6); smaller values measured the same, and
    bound_push / bound_frac down to 1e-8 changed nothing. ``tolerance`` 1e-6 as for IPOPT.
    ``jit=True``: the NLP's functions compiled to C and loaded (``jit_library``).
    """

    name = "fatrop"
    description = "fatrop, multiple shooting, structure detected"

    def __init__(self, sizes: Sizes | None = None, *, tol: float = 1e-6, max_iter: int = 500,
                 mu_init: float = 1e-2, fatrop: dict | None = None, jit: bool = False):
        super().__init__(sizes)
        _check_options(self.name, tol=tol, max_iter=max_iter, mu_init=mu_init, options=fatrop)
        self.tx = _Stagewise(self.form)
        opts = {"print_level": 0, "tolerance": tol, "max_iter": max_iter, "mu_init": mu_init}
        opts.update(fatrop or {})
        options: dict[str, Any] = {"structure_detection": "auto", "equality": [True] * self.tx.n_g, "fatrop": opts}
        if jit:  # the same NLP's functions, compiled (see jit_library)
            lib, self.jit_info = jit_library("fatrop", self.tx.nlp(), options)
            t0 = time.perf_counter()
            self._solver = cs.nlpsol("fatrop_ms", "fatrop", str(lib),
                                     dict(options, print_time=False))
            self.jit_info["load_s"] = time.perf_counter() - t0
        else:
            self._solver = cs.nlpsol("fatrop_ms", "fatrop", self.tx.nlp(),
                                     dict(options, expand=True, print_time=False))

    def solve(self, p: np.ndarray, nu_warm: np.ndarray) -> SolveOutcome:
        p, nu_warm = self._check(p, nu_warm)
        lo, hi = self._box(p)
        nu0 = np.clip(nu_warm, lo, hi)
        lbw, ubw = self.tx.bounds(p)
        args = dict(x0=self.tx.primal(p, nu0), p=p, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0)
        try:
            res, wall, cpu = self._timed(self._solver, args)
            stats = self.last_stats = self._solver.stats()
        except Exception:  # noqa: BLE001 - never throw on a failed solve
            return self._failed(nu0, p)
        nu = np.clip(self.tx.plan(res["x"]), lo, hi)
        if not np.all(np.isfinite(nu)):
            return self._outcome(nu0, p, Status.ERROR, stats.get("iter_count", 0), wall, cpu)
        status = _fatrop_status(stats)
        objective = float(res["f"]) if status is Status.CONVERGED else None
        return self._outcome(nu, p, status, stats.get("iter_count", 0), wall, cpu, objective)


# ------------------------------------------------------------------------------------------
# Sized to the slots that are switched on
# ------------------------------------------------------------------------------------------

def _round_up(n: int, cap: int) -> int:
    """The next power of two >= n (at least 1, at most cap): few sizes, so few NLPs to build."""
    k = 1
    while k < n:
        k *= 2
    return min(k, cap)


class SlotSized:
    """A baseline on the NLP sized to the slots switched on at each step.

    The full-layout NLP evaluates every static, moving and boundary slot at every stage,
    switched on or not; a user who picks IPOPT sizes the problem to the obstacles present. So
    the parameter vector is repacked into a layout with the live rows only (counts rounded up to
    powers of two, so that a handful of NLPs serve a whole run) and solved by the baseline built
    for that layout, from the same ``ocp`` pieces. Off rows contribute exactly zero, so both
    layouts have the same cost, and the outcome's cost is the sized NLP's.

    The multipliers do not depend on the slot counts (the constraints are the dynamics and the
    box), so a dual warm start carries over when the size changes between steps.
    """

    def __init__(self, cls, sizes: Sizes | None = None, **options):
        self.cls, self.options = cls, options
        self.name = cls.name
        self.form = Formulation(Sizes() if sizes is None else sizes)
        self.sizes, self.layout = self.form.sizes, self.form.layout
        self._solvers: dict[Sizes, Any] = {}  # a _CasadiBaseline, or another class (acados)
        self._last: Any = None
        self.build_s: dict[str, float] = {}  # construction time per size tag
        self.jit_s: dict[str, dict] = {}  # per size tag, for a compiled baseline: its jit_info

    def compact(self, p: np.ndarray) -> tuple[Sizes, np.ndarray]:
        """The sizes of the live rows and p repacked into their layout."""
        parts = self.layout.unpack(p)
        live = {name: parts[name][parts[name][:, enc.offset("on")] != 0]
                for name, enc in (("boundary", BOUNDARY), ("static", STATIC), ("moving", MOVING))}
        full = self.sizes
        small = Sizes(horizon=full.horizon, dt=full.dt, n_path=full.n_path,
                      n_static=_round_up(len(live["static"]), full.n_static),
                      n_moving=_round_up(len(live["moving"]), full.n_moving),
                      n_boundary=_round_up(len(live["boundary"]), full.n_boundary))
        lay = ParamLayout(small)
        blocks: dict[str, Any] = {k: v for k, v in parts.items() if k not in live}  # pack's keywords
        for name, rows in live.items():
            block = lay.empty(name)
            block[: len(rows)] = rows
            blocks[name] = block
        return small, lay.pack(**blocks)

    def for_size(self, sizes: Sizes) -> Any:
        """The baseline built for ``sizes`` (built on first use, then cached)."""
        solver = self._solvers.get(sizes)
        if solver is None:
            t0 = time.perf_counter()
            solver = self._solvers[sizes] = self.cls(sizes, **self.options)
            self.build_s[sizes.tag()] = time.perf_counter() - t0
            if getattr(solver, "jit_info", None):
                self.jit_s[sizes.tag()] = dict(solver.jit_info)
            if getattr(solver, "build_info", None):  # acados: generated code, built or cached
                self.jit_s[sizes.tag()] = dict(solver.build_info)
        return solver

    def solve(self, p: np.ndarray, nu_warm: np.ndarray) -> SolveOutcome:
        p = self.layout.check(p, self.name)
        sizes, small = self.compact(p)
        solver = self.for_size(sizes)
        last = self._last
        if isinstance(last, _WarmIpopt) and isinstance(solver, _WarmIpopt) and last is not solver:
            solver._lam_x, solver._lam_g, solver._last_nu = last._lam_x, last._lam_g, last._last_nu
        elif last is not None and last is not solver and hasattr(solver, "adopt_duals"):
            solver.adopt_duals(last)  # a non-CasADi baseline (acados) carries its own
        self._last = solver
        # off rows contribute exactly zero, so the sized NLP's cost is the full layout's
        return solver.solve(small, nu_warm)

    @property
    def last_stats(self) -> dict:
        return {} if self._last is None else self._last.last_stats


_FULL: dict[str, type[_CasadiBaseline]] = {
    cls.name: cls for cls in (IpoptSingleShooting, IpoptMultipleShooting, FatropMultipleShooting)}
#: the baselines that also come compiled ("-jit"): sized, their functions compiled to C
_JIT: dict[str, type[_CasadiBaseline]] = {"ipopt-ms-jit": IpoptMultipleShooting, "fatrop-jit": FatropMultipleShooting}
#: name -> factory(sizes, **options): each baseline at its best (sized to the live slots), the
#: same on the full layout ("-full"), for the comparison with and without dead slots, and the
#: sized multiple-shooting ones with their functions compiled ("-jit")
BASELINES: dict[str, Callable[..., _CasadiBaseline | SlotSized]] = {
    **{name: (lambda sizes=None, _c=cls, **o: SlotSized(_c, sizes, **o)) for name, cls in _FULL.items()},
    **{f"{name}-full": cls for name, cls in _FULL.items()},
    **{name: (lambda sizes=None, _c=cls, **o: SlotSized(_c, sizes, jit=True, **o))
       for name, cls in _JIT.items()},
}


def description(name: str) -> str:
    """What the baseline ``name`` (a key of ``BASELINES``) is, in one line."""
    if name in _JIT:
        return _JIT[name].description + ", sized to the slots switched on, functions compiled to C"
    full = name.endswith("-full")
    what = _FULL[name.removesuffix("-full")].description
    return what + (", every slot of the full layout" if full else ", sized to the slots switched on")


def make(name: str, sizes: Sizes | None = None, **options):
    """A CasADi baseline by name (a key of ``BASELINES``); options go to its class."""
    try:
        factory = BASELINES[name]
    except KeyError:
        raise ValueError(f"unknown CasADi baseline {name!r}; choose one of "
                         f"{', '.join(BASELINES)}") from None
    solver = factory(sizes, **options)
    solver.name = name
    return solver
