"""Paired solver benchmark: the same problems, the same warm starts, one common judge.

The closed loop is driven by PANOC. At every step the exact parameter vector and warm start that
PANOC got are handed to every other solver; each solution is judged by the one CasADi cost
function and its largest bound violation. Ratios are taken pair by pair (same step). Then, unless
disabled, the loop is run again driven by each baseline, to compare closed-loop outcomes.
"""
from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from .api import simulate
from .metrics import compute_metrics
from .mpc import MpcConfig
from .ocp import Formulation, Sizes
from .solvers import Status, make_solver

DRIVER = "panoc"
ABS_SLACK = 1e-3  # cost units: "within 1 %" also passes within this absolute slack (tiny costs)


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def provenance() -> dict:
    import casadi

    from .solvers.panoc import PanocSettings, extension

    ext = extension()
    return {
        "build_profile": ext.build_profile(),
        "sizes": dict(ext.SIZES),
        "panoc_settings": PanocSettings().kwargs(),
        "casadi": casadi.__version__,
        "numpy": np.__version__,
        "optimization_engine": ext.ENGINE_VERSION,
        "python": platform.python_version(),
        "cpu": _cpu(),
        "cores": os.cpu_count(),
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def _violation(nu: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    nu = np.asarray(nu, float).reshape(-1, 3)
    if not np.all(np.isfinite(nu)):
        return float("inf")
    return float(max(np.max(nu - hi, initial=0.0), np.max(lo - nu, initial=0.0), 0.0))


def _stats(x) -> dict:
    x = np.asarray([v for v in x if np.isfinite(v)], float)
    if x.size == 0:
        return {"median": None, "p95": None, "max": None}
    return {"median": float(np.median(x)), "p95": float(np.percentile(x, 95)), "max": float(np.max(x))}


def paired_run(scenario, solvers: dict, form: Formulation, progress=None) -> tuple[list[dict], dict]:
    """Drive the loop with PANOC; solve each step's problem with every solver. Returns records."""
    judge = form.cost_function
    layout = form.layout
    records: list[dict] = []

    def on_step(k, eta, res):
        p, warm = res.params, res.warm
        lo, hi = p[layout["nu_min"]], p[layout["nu_max"]]
        rec = {"scenario": scenario.name, "step": k, "t": k * form.sizes.dt, "solvers": {}}
        outcomes = {DRIVER: res.outcome}
        for name, solver in solvers.items():
            if name == DRIVER:
                continue
            outcomes[name] = solver.solve(p, warm)
        for name, out in outcomes.items():
            nu = np.asarray(out.nu, float)
            cost = float(judge(nu.ravel(), p)) if np.all(np.isfinite(nu)) else float("nan")
            rec["solvers"][name] = {
                "wall_ms": float(out.solve_ms), "cpu_ms": None if out.cpu_ms is None else float(out.cpu_ms),
                "iterations": int(out.iterations), "status": out.status,
                "cost": cost if np.isfinite(cost) else None,
                "bound_violation": _violation(nu, lo, hi),
            }
        records.append(rec)
        if progress:
            progress()

    run = simulate(scenario, config=MpcConfig(sizes=form.sizes), solver=solvers[DRIVER], on_step=on_step)
    return records, compute_metrics(run)


def summarize(records: list[dict], names: list[str]) -> dict:
    """Per-solver summary with pairwise ratios to PANOC (median of per-step ratios)."""
    summary = {}
    for name in names:
        times, ratios, within, within_abs, within_big = [], [], [], [], []
        failures, capped, viol, iters = 0, 0, [], []
        for rec in records:
            s = rec["solvers"].get(name)
            d = rec["solvers"].get(DRIVER)
            if s is None or d is None:
                continue
            times.append(s["wall_ms"])
            iters.append(s["iterations"])
            viol.append(s["bound_violation"])
            if Status(s["status"]).failed or s["cost"] is None or s["bound_violation"] > 1e-6:
                failures += 1  # no usable plan
            elif s["status"] != Status.CONVERGED:
                capped += 1  # stopped by its iteration or time cap: the best iterate, usable
            if d["wall_ms"] > 0:
                ratios.append(s["wall_ms"] / d["wall_ms"])
            if s["cost"] is not None and d["cost"] is not None:
                gap = d["cost"] - s["cost"]
                within.append(gap <= 0.01 * abs(s["cost"]))
                within_abs.append(gap <= 0.01 * abs(s["cost"]) + ABS_SLACK)
                if abs(s["cost"]) >= ABS_SLACK:
                    within_big.append(gap <= 0.01 * abs(s["cost"]))
        st = _stats(times)
        summary[name] = {
            "steps": len(times),
            "median_ms": st["median"], "p95_ms": st["p95"], "max_ms": st["max"],
            "failures": failures,
            "capped": capped,
            "median_iterations": float(np.median(iters)) if iters else None,
            "max_bound_violation": float(max(viol)) if viol else None,
            "median_ratio_to_panoc": float(np.median(ratios)) if ratios else None,
            "cost_within_1pct": float(np.mean(within)) if within else None,
            "cost_within_1pct_or_1e-3": float(np.mean(within_abs)) if within_abs else None,
            # the 1 % test on steps whose baseline cost is >= 1e-3 (below that, both solvers sit
            # at their own tolerances: transit steps cost ~1e-8)
            "cost_within_1pct_where_cost_ge_1e-3": float(np.mean(within_big)) if within_big else None,
            "steps_cost_ge_1e-3": len(within_big),
        }
    return summary


def cost_gaps(records: list[dict], name: str) -> np.ndarray:
    """Relative gaps (J_panoc - J_other) / max(|J_other|, 1e-9), step by step."""
    out = []
    for rec in records:
        s, d = rec["solvers"].get(name), rec["solvers"].get(DRIVER)
        if s and d and s["cost"] is not None and d["cost"] is not None:
            out.append((d["cost"] - s["cost"]) / max(abs(s["cost"]), 1e-9))
    return np.asarray(out)


def _markdown(prov: dict, summary: dict, closed: dict, names: list[str], records) -> str:
    lines = ["# autoberth bench", "",
             f"Build `{prov['build_profile']}`, sizes {prov['sizes']}, casadi {prov['casadi']}, "
             f"optimization_engine {prov['optimization_engine']}, CPU {prov['cpu']} ({prov['cores']} cores), "
             f"OPENBLAS_NUM_THREADS={prov['OPENBLAS_NUM_THREADS']}, {prov['date']}.", "",
             "Paired: every solver gets PANOC's parameters and warm start at every step; costs are the "
             "one CasADi cost function evaluated at each solver's plan.", "",
             "| solver | steps | median ms | p95 ms | max ms | ratio to PANOC (median of pairs) | "
             "failures | capped | cost within 1 % | within 1 % or 1e-3 | within 1 % where cost ≥ 1e-3 | "
             "max bound violation |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def f(x, fmt="{:.3f}"):
        return "—" if x is None else fmt.format(x)

    for n in names:
        s = summary[n]
        lines.append(f"| {n} | {s['steps']} | {f(s['median_ms'])} | {f(s['p95_ms'])} | {f(s['max_ms'])} | "
                     f"{f(s['median_ratio_to_panoc'], '{:.1f}×')} | {s['failures']} | {s['capped']} | "
                     f"{f(s['cost_within_1pct'], '{:.1%}')} | {f(s['cost_within_1pct_or_1e-3'], '{:.1%}')} | "
                     f"{f(s['cost_within_1pct_where_cost_ge_1e-3'], '{:.1%}')} ({s['steps_cost_ge_1e-3']}) | "
                     f"{f(s['max_bound_violation'], '{:.1e}')} |")
    lines += ["", "## Cost gaps (PANOC minus baseline, relative)", "",
              "| baseline | p5 | median | p95 | max |", "|---|---|---|---|---|"]
    for n in names:
        if n == DRIVER:
            continue
        g = cost_gaps(records, n)
        if g.size:
            lines.append(f"| {n} | {np.percentile(g, 5):.2e} | {np.median(g):.2e} | "
                         f"{np.percentile(g, 95):.2e} | {np.max(g):.2e} |")
    if closed:
        lines += ["", "## Closed loops driven by each solver", "",
                  "| scenario | solver | docked | time s | pos err m | heading err deg | min clearance m | "
                  "median ms | p95 ms | failures |", "|---|---|---|---|---|---|---|---|---|---|"]
        for (sc, n), m in sorted(closed.items()):
            sm = m["solve_ms"]
            lines.append(f"| {sc} | {n} | {m['docked']} | {f(m['time_to_dock_s'], '{:.1f}')} | "
                         f"{f(m['final_position_error_m'])} | {f(m['final_heading_error_deg'], '{:.2f}')} | "
                         f"{f(m['min_clearance_m'], '{:.2f}')} | {f(sm['median'])} | {f(sm['p95'])} | "
                         f"{m['solver_failures']} |")
    return "\n".join(lines) + "\n"


def _save(fig, ax, path: Path, xlabel: str, ylabel: str, title: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title(title)
    fig.savefig(path, dpi=120)


def _plots(records, names, out: Path) -> None:
    from matplotlib.figure import Figure

    def times(n):
        return [r["solvers"][n]["wall_ms"] for r in records if n in r["solvers"]]

    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for n in names:
        t = np.sort(times(n))
        if t.size:
            ax.step(t, np.arange(1, t.size + 1) / t.size, where="post", label=n)
    ax.set_xscale("log")
    _save(fig, ax, out / "solve_time_cdf.png", "solve time per MPC step (ms, log)",
          "fraction of steps", "CDF of solve times (paired, same problems)")

    fig = Figure(figsize=(9, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for n in names:
        y = times(n)
        ax.plot(np.arange(len(y)), y, lw=0.8, label=n)
    ax.set_yscale("log")
    _save(fig, ax, out / "solve_time_along_run.png", "MPC step (all scenarios, in order)",
          "solve time (ms, log)", "Solve time along the runs")

    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for n in names:
        if n == DRIVER:
            continue
        g = cost_gaps(records, n)
        if g.size:
            ax.hist(np.clip(g, -0.05, 0.05), bins=80, histtype="step", label=n)
    ax.axvline(0.01, color="k", ls="--", lw=0.8)
    _save(fig, ax, out / "cost_gaps.png", "(J_panoc − J_baseline) / |J_baseline|  (clipped to ±5 %)",
          "steps", "Cost gaps: left of 0 PANOC is better")


def run_bench(scenarios, solver_names, horizons=(40,), out: Path = Path("bench-out"),
              closed_loop: bool = True) -> int:
    from rich.console import Console
    from rich.progress import Progress

    from .solvers.panoc import extension

    console = Console(stderr=True)
    prov = provenance()
    if prov["build_profile"] != "release":
        raise RuntimeError(f"refusing to benchmark a {prov['build_profile']} build: run ./build.sh")
    sizes = Sizes(**extension().SIZES)
    for h in horizons:
        if h != sizes.horizon:
            console.print(f"[yellow]horizon {h}: the compiled solver is N = {sizes.horizon}; "
                          f"run the scaling study (--horizon {h}) to bench it[/]")
    names = [DRIVER] + [n for n in solver_names if n != DRIVER]
    form = Formulation(sizes)
    out.mkdir(parents=True, exist_ok=True)
    records: list[dict] = []
    closed: dict = {}
    with Progress(console=console, transient=True) as bar:
        for sc in scenarios:
            solvers = {n: make_solver(n, sizes) for n in names}
            steps = int(np.ceil(sc.goal.time_limit / sizes.dt))
            task = bar.add_task(f"paired {sc.name}", total=steps)
            recs, metrics = paired_run(sc, solvers, form, progress=lambda: bar.advance(task))
            bar.update(task, completed=steps)
            records += recs
            closed[(sc.name, DRIVER)] = metrics
            if closed_loop:
                for n in names[1:]:
                    task = bar.add_task(f"closed loop {sc.name} / {n}", total=sc.goal.time_limit)
                    run = simulate(sc, solver=n, config=MpcConfig(sizes=sizes),
                                  progress=lambda t, total, task=task: bar.update(task, completed=t))
                    closed[(sc.name, n)] = compute_metrics(run)
                    bar.update(task, completed=sc.goal.time_limit)
    summary = summarize(records, names)
    doc = {"provenance": prov, "summary": summary,
           "closed_loop": [{"scenario": s, "solver": n, **m} for (s, n), m in closed.items()],
           "steps": records}
    (out / "bench.json").write_text(json.dumps(doc, indent=1, allow_nan=False))
    md = _markdown(prov, summary, closed, names, records)
    (out / "bench.md").write_text(md)
    _plots(records, names, out)
    print(md)
    return 0
