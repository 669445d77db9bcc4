"""Work against precision: each solver's time against its cost gap to a tight optimum, as its
tolerance is swept, on the same recorded problems.

    OPENBLAS_NUM_THREADS=1 python -m autoberth.bench.work_precision \
        scenarios/krossholmen.toml scenarios/sharp-turn.toml --out docs/results/work-precision

The problems are every step of PANOC-driven closed loops (its parameters and warm start, as the
paired bench keeps them). The reference is IPOPT-MS (compiled) at tol 1e-9 from the same warm
start. Each configuration solves all problems in order, one configuration per pass (its warm
duals carry from step to step, as in a loop). For each: the median and p95 of the whole call's
wall time (and of its CPU time), and the p50 / p99 of the relative cost gap
(J - J_ref) / |J_ref| on the problems whose reference cost is at least 1e-3 (below that both
sit at their own tolerances, as in the bench), every plan judged by the one cost function.

Sweeps: PANOC's fixed rule (``gradient_tolerance`` None, the bound ``tolerance``), PANOC's
gradient rule (``gradient_tolerance`` eps, bound eps * gamma_0 clamped to [2e-6, 1e-5]; the
default 3e-3) without restarts (the default) and with one, and the rule without its ceiling
and floor; IPOPT-MS-JIT's and
fatrop-JIT's ``tol``; acados-sqp's four KKT tolerances (set at run time, the generated solver
is the same); acados-rti (one point: one iteration).
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

MIN_COST = 1e-3


def record_steps(files: list[str], every: int = 1, log=None) -> dict[str, np.ndarray]:
    """Every ``every``-th step of the PANOC-driven loop of each scenario file: its parameters
    (``params``), the warm start the controller gave the solver (``warm``), the scenario's stem
    (``source``) and the step (``step``)."""
    from ..api import simulate
    from ..scenario import load_scenario

    params, warm, source, step = [], [], [], []

    def keep(stem):
        def on_step(k, eta, res):
            if k % every == 0:
                params.append(np.array(res.params, float))
                warm.append(np.array(res.warm, float))
                source.append(stem)
                step.append(k)
        return on_step

    for f in files:
        n = len(step)
        simulate(load_scenario(f), on_step=keep(Path(f).stem))
        if log is not None:
            log(f"{f}: {len(step) - n} problems")
    return {"params": np.array(params), "warm": np.array(warm), "source": np.array(source),
            "step": np.array(step, dtype=np.int64)}


def record(files: list[str]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(params, warm start) of every step of each scenario's PANOC-driven loop."""
    d = record_steps(files)
    return list(zip(d["params"], d["warm"]))


def configurations(sizes):
    """(family, label, parameter value, factory) for every point of the sweeps."""
    from ..solvers import acados, casadi_nlp
    from ..solvers.panoc import PanocSettings, PanocSolver

    def panoc(**kw):
        return lambda: PanocSolver(sizes, settings=PanocSettings(**kw))

    out: list[tuple[str, str, float | None, Any]] = []
    for tol in (1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
        out.append(("panoc fixed bound", f"tolerance {tol:g}", tol,
                    panoc(tolerance=tol, gradient_tolerance=None)))
    for eps in (1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4):
        out.append(("panoc gradient rule, clamped [2e-6, 1e-5], one restart", f"eps {eps:g}", eps,
                    panoc(gradient_tolerance=eps, max_restarts=1)))
    for eps in (3e-2, 1e-2, 3e-3, 1e-3):
        out.append(("panoc gradient rule, clamped [2e-6, 1e-5], no restarts", f"eps {eps:g}", eps,
                    panoc(gradient_tolerance=eps, max_restarts=0)))
    for eps in (1e-2, 3e-3, 1e-3, 3e-4):
        out.append(("panoc gradient rule, clamped [1e-9, 1]", f"eps {eps:g}", eps,
                    panoc(gradient_tolerance=eps, tolerance=1e-9, max_tolerance=1.0)))
    for name in ("ipopt-ms-jit", "fatrop-jit"):
        for tol in (1e-2, 1e-3, 1e-4, 1e-6, 1e-8):
            out.append((name, f"tol {tol:g}", tol,
                        lambda name=name, tol=tol: casadi_nlp.make(name, sizes, tol=tol)))
    for tol in (1e-2, 1e-3, 1e-4, 1e-6, 1e-8):
        out.append(("acados-sqp", f"tol {tol:g}", tol,
                    lambda tol=tol: _acados_at(acados.make("acados-sqp", sizes), tol)))
    out.append(("acados-rti", "one iteration", None, lambda: acados.make("acados-rti", sizes)))
    return out


class _AtTolerance:
    """acados-sqp with its KKT tolerances set at run time on every size's solver."""

    def __init__(self, solver, tol: float):
        self.solver, self.tol = solver, tol
        self.name = solver.name

    def prebuild(self, params) -> None:
        from . import prebuild

        prebuild(self.solver, params)
        for s in self.solver._solvers.values():
            for field in ("tol_stat", "tol_eq", "tol_ineq", "tol_comp"):
                s._solver.options_set(field, float(self.tol))

    def solve(self, p, warm):
        return self.solver.solve(p, warm)


def _acados_at(solver, tol):
    return _AtTolerance(solver, tol)


def _pass(solver, problems, judge) -> dict:
    from . import prebuild

    if isinstance(solver, _AtTolerance):
        solver.prebuild([p for p, _ in problems])
    else:
        prebuild(solver, [p for p, _ in problems])
    wall, cpu, cost, its, status = [], [], [], [], []
    for p, warm in problems:
        c0, t0 = time.process_time(), time.perf_counter()
        out = solver.solve(p, warm)
        wall.append((time.perf_counter() - t0) * 1000.0)
        cpu.append((time.process_time() - c0) * 1000.0)
        nu = np.asarray(out.nu, float)
        cost.append(float(judge(nu.ravel(), p)) if np.all(np.isfinite(nu)) else float("nan"))
        its.append(out.iterations)
        status.append(str(out.status))
    return {"wall_ms": wall, "cpu_ms": cpu, "cost": cost, "iterations": its, "status": status}


def run(files: list[str], out: Path, log=print, only: str | None = None) -> dict:
    """Every configuration (or those whose family contains ``only``) on the problems of
    ``files``; writes work-precision.json, .csv and the two plots into ``out``."""
    from ..ocp import Formulation
    from ..solvers import casadi_nlp
    from ..solvers.panoc import compiled_sizes

    sizes = compiled_sizes()
    form = Formulation(sizes)
    judge = form.cost_function
    problems = record(files)
    log(f"{len(problems)} problems from {', '.join(files)}")
    ref = _pass(casadi_nlp.make("ipopt-ms-jit", sizes, tol=1e-9), problems, judge)
    jref = np.asarray(ref["cost"])
    big = np.isfinite(jref) & (np.abs(jref) >= MIN_COST)
    rows = []
    chosen = [c for c in configurations(sizes) if only is None or only in c[0]]
    if not chosen:
        raise ValueError(f"no configuration family contains {only!r}")
    for family, label, value, factory in chosen:
        r = _pass(factory(), problems, judge)
        j = np.asarray(r["cost"])
        gap = (j[big] - jref[big]) / np.abs(jref[big])
        ok = np.isfinite(gap)
        row = {"family": family, "setting": label, "value": value, "problems": len(problems),
               "judged": int(big.sum()),
               "median_ms": float(np.median(r["wall_ms"])), "p95_ms": float(np.percentile(r["wall_ms"], 95)),
               "cpu_median_ms": float(np.median(r["cpu_ms"])), "cpu_p95_ms": float(np.percentile(r["cpu_ms"], 95)),
               "gap_p50": float(np.median(gap[ok])), "gap_p99": float(np.percentile(gap[ok], 99)),
               "gap_max": float(np.max(gap[ok])), "within_1pct": float(np.mean(gap[ok] <= 0.01)),
               "median_iterations": float(np.median(r["iterations"])),
               "p95_iterations": float(np.percentile(r["iterations"], 95)),
               "p99_iterations": float(np.percentile(r["iterations"], 99)),
               "step_bound": int(sum(s == "step_bound" for s in r["status"])),
               "not_converged": int(sum(s not in ("converged", "step_bound") for s in r["status"]))}
        rows.append(row)
        log(f"{family} {label}: median {row['median_ms']:.3f} ms p95 {row['p95_ms']:.3f}, gap p50 "
            f"{row['gap_p50']:.2e} p99 {row['gap_p99']:.2e} max {row['gap_max']:.2e}")
    out.mkdir(parents=True, exist_ok=True)
    doc = {"scenarios": files, "problems": len(problems), "reference": "ipopt-ms-jit tol 1e-9",
           "reference_median_ms": float(np.median(ref["wall_ms"])), "rows": rows}
    (out / "work-precision.json").write_text(json.dumps(doc, indent=1))
    with (out / "work-precision.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    plot(rows, out / "work-precision.png")
    plot(rows, out / "work-precision-cpu.png", clock="cpu_")
    return doc


def plot(rows: list[dict], path: Path, clock: str = "") -> None:
    """Median time against the p50 gap, p95 time against the p99 gap; ``clock`` "" for the
    wall clock, "cpu_" for the process CPU time (on a shared machine the wall-clock tails
    include the time the process waited for a core)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.8), layout="constrained")
    for i, (q, t) in enumerate((("gap_p50", f"{clock}median_ms"), ("gap_p99", f"{clock}p95_ms"))):
        ax = fig.add_subplot(1, 2, i + 1)
        for fam in dict.fromkeys(r["family"] for r in rows):
            pts = [r for r in rows if r["family"] == fam]
            x = [max(abs(r[q]), 1e-12) for r in pts]
            ax.plot(x, [r[t] for r in pts], "o-", label=fam, ms=4)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"|relative cost gap to IPOPT at 1e-9|, {q[4:]} (floored at 1e-12)")
        ax.set_ylabel(f"{t.replace('_ms', '').replace('cpu_', 'CPU ')} time per solve (ms, whole call)")
        ax.grid(True, which="both", alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7)
    fig.suptitle("Work against precision on the same recorded problems")
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="+")
    ap.add_argument("--out", default="work-precision")
    ap.add_argument("--only", help="run only the families whose name contains this (e.g. panoc)")
    args = ap.parse_args(argv)
    try:
        run(args.scenarios, Path(args.out), log=lambda m: print(m, file=sys.stderr, flush=True),
            only=args.only)
    except ValueError as exc:
        print(f"work_precision: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
