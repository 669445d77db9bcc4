"""Paired solver benchmark: the same problems, the same warm starts, one common judge.

The closed loop is driven by PANOC (reproducible: no clock cap). The exact parameter vector
and warm start that PANOC got at every step are kept and handed to every other solver, one
solver per pass over the kept steps (no solver runs between another's calls); each solution is
judged by the one CasADi cost function and its largest bound violation. Every solver is timed
the same way: the whole call from Python (checks, scaling, repacking included), with the
solver's own internal time recorded beside it. Ratios are taken pair by pair (same step).

Rows:

- ``ipopt-ms``, ``ipopt-ss``, ``fatrop``: each baseline at its best, on the NLP sized to the
  slots switched on at that step (``solvers.casadi_nlp.SlotSized``); ``*-full``: the same on
  the full layout, every slot evaluated; ``ipopt-ms-jit``, ``fatrop-jit``: the sized ones with
  the NLP's functions compiled to C (``solvers.casadi_nlp.jit_library``, cached in the per-user
  JIT cache folder, ``casadi_nlp.jit_dir()``;
  ``bench.json`` records per size whether it was compiled or loaded from the cache, and the
  seconds), not in the default list: the first run compiles ~30 s per size and solver;
- ``panoc-casadi``: PANOC on the C code opengen generated from the CasADi formulation (the
  same iterations as ``panoc``; the evaluator is what differs);
- ``acados-sqp``, ``acados-rti``: acados' SQP with HPIPM, to convergence and one real-time
  iteration per step (``solvers.acados``), sized like the CasADi baselines; the generated
  solvers are built in build/acados/gen, once per size (~20 s each at the sizes the shipped
  scenarios meet), then loaded; in the default rows where acados is set up (``default_solvers``);
- ``panoc-rt4.5``, ``panoc-rt10``: PANOC with the real-time wall-clock cap (4.5 ms, 10 ms) on
  the same problems: how often the cap binds and what it costs. Timing-dependent by nature, so
  measured apart from the reproducible rows.

Every size a sized row meets is built (its NLP, JIT library or acados solver) before that
row's timed pass (``prebuild``), so no timed call constructs or compiles anything.

Then, unless disabled, the loop is run again driven by each best-configured baseline, to
compare closed-loop outcomes.
"""
from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from ..api import simulate
from ..control.mpc import MpcConfig
from ..ocp import Formulation, Sizes
from ..outputs.metrics import compute_metrics
from ..solvers import Status, make_solver

DRIVER = "panoc"
ABS_SLACK = 1e-3  # cost units: "within 1 %" also passes within this absolute slack (tiny costs)
TIGHT_SLACK = 1e-6  # the same with a slack far below any gap that matters
REALTIME_CAPS_MS = (4.5, 10.0)  # the real-time rows: PANOC with these wall-clock caps
DEFAULT_SOLVERS = ("panoc", "ipopt-ms", "fatrop", "ipopt-ss", "ipopt-ms-full", "fatrop-full",
                   "ipopt-ss-full", "panoc-casadi")
ACADOS_ROWS = ("acados-sqp", "acados-rti")


def default_solvers() -> tuple[str, ...]:
    """The default rows: ``DEFAULT_SOLVERS``, and the acados rows where acados is set up (a
    source checkout after ./build.sh; an installed wheel has no acados)."""
    from ..solvers.acados import is_set_up

    return DEFAULT_SOLVERS + (ACADOS_ROWS if is_set_up() else ())


def realtime_name(cap_ms: float) -> str:
    return f"panoc-rt{cap_ms:g}"


class _Timed:
    """A solver whose every ``solve`` is timed as a whole call from Python (``last_call_ms``)."""

    def __init__(self, inner):
        self.inner = inner
        self.last_call_ms = float("nan")

    def solve(self, p, nu_warm):
        t0 = time.perf_counter()
        out = self.inner.solve(p, nu_warm)
        self.last_call_ms = (time.perf_counter() - t0) * 1000.0
        return out

    def __getattr__(self, name):
        return getattr(self.inner, name)


def _solver(name: str, sizes: Sizes):
    """A bench row by name: a registered solver, or PANOC with a real-time cap."""
    for cap in REALTIME_CAPS_MS:
        if name == realtime_name(cap):
            from ..solvers.panoc import PanocSettings, PanocSolver

            solver = PanocSolver(sizes, settings=PanocSettings.realtime(cap))
            solver.name = name
            return solver
    return make_solver(name, sizes)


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

    from ..solvers.panoc import PanocSettings, extension

    ext = extension()
    return {
        "build_profile": ext.build_profile(),
        "rustflags": ext.RUSTFLAGS,
        "sizes": dict(ext.SIZES),
        "panoc_settings": PanocSettings().kwargs(),
        "casadi": casadi.__version__,  # type: ignore[attr-defined]  # not in casadi's stubs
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
    x = np.asarray([v for v in x if v is not None and np.isfinite(v)], float)
    if x.size == 0:
        return {"median": None, "p95": None, "p99": None, "max": None}
    return {"median": float(np.median(x)), "p95": float(np.percentile(x, 95)),
            "p99": float(np.percentile(x, 99)), "max": float(np.max(x))}


def prebuild(solver, params) -> int:
    """Build, before the timed pass, every problem size a sized baseline will meet on these
    parameter vectors (its NLP, its JIT library, its generated acados solver): the timed calls
    then never construct or compile. Returns the number of sizes built."""
    compact, for_size = getattr(solver, "compact", None), getattr(solver, "for_size", None)
    if compact is None or for_size is None:
        return 0  # PANOC and the full-layout baselines are built in their constructor
    sizes = {compact(p)[0] for p in params}
    for size in sorted(sizes, key=lambda s: s.tag()):
        for_size(size)
    return len(sizes)


def paired_run(scenario, solvers: dict, form: Formulation, progress=None) -> tuple[list[dict], dict]:
    """Drive the loop with PANOC, keeping every step's problem (parameters and warm start); then
    solve the kept problems with every other solver, one solver per pass. Returns records.

    One pass per solver: a controller runs one solver, so none is timed with another's code
    and data evicted from the caches between its calls (interleaved, every solver ran slower:
    PANOC's median was 0.81 ms against 0.65 ms alone, IPOPT-MS's 16 ms against about 9).
    PANOC is timed inside the closed loop, with the supervisor's work between its calls; the
    others back to back, which can only favour them."""
    judge = form.cost_function
    layout = form.layout
    timed = {name: _Timed(s) for name, s in solvers.items()}
    problems: list[tuple[np.ndarray, np.ndarray]] = []
    outcomes: list[dict] = []

    def on_step(k, eta, res):
        problems.append((np.array(res.params, float), np.array(res.warm, float)))
        outcomes.append({DRIVER: (res.outcome, timed[DRIVER].last_call_ms)})
        if progress:
            progress()

    run = simulate(scenario, config=MpcConfig(sizes=form.sizes), solver=timed[DRIVER], on_step=on_step)
    for name, solver in timed.items():
        if name == DRIVER:
            continue
        prebuild(solver.inner, [p for p, _ in problems])  # no build or compile in a timed call
        for (p, warm), out in zip(problems, outcomes):
            out[name] = (solver.solve(p, warm), solver.last_call_ms)
            if progress:
                progress()
    records: list[dict] = []
    for k, ((p, _), outs) in enumerate(zip(problems, outcomes)):
        lo, hi = p[layout["nu_min"]], p[layout["nu_max"]]
        rec = {"scenario": scenario.name, "step": k, "t": k * form.sizes.dt, "solvers": {}}
        for name, (out, wall_ms) in outs.items():
            nu = np.asarray(out.nu, float)
            cost = float(judge(nu.ravel(), p)) if np.all(np.isfinite(nu)) else float("nan")
            rec["solvers"][name] = {
                "wall_ms": wall_ms,  # the whole call from Python
                "internal_ms": float(out.solve_ms),  # the solver's own clock
                "cpu_ms": None if out.cpu_ms is None else float(out.cpu_ms),
                "iterations": int(out.iterations), "status": str(out.status),
                "cost": cost if np.isfinite(cost) else None,
                "bound_violation": _violation(nu, lo, hi),
            }
        records.append(rec)
    return records, compute_metrics(run)


def summarize(records: list[dict], names: list[str]) -> dict:
    """Per-solver summary with pairwise ratios to PANOC (median of per-step ratios)."""
    summary = {}
    d_times = [r["solvers"][DRIVER]["wall_ms"] for r in records if DRIVER in r["solvers"]]
    d_median = float(np.median(d_times)) if d_times else None
    for name in names:
        times, internal, ratios, iters, cpu = [], [], [], [], []
        within, within_abs, within_tight, within_big = [], [], [], []
        failures, capped, at_cap, viol = 0, 0, 0, []
        for rec in records:
            s, d = rec["solvers"].get(name), rec["solvers"].get(DRIVER)
            if s is None or d is None:
                continue
            times.append(s["wall_ms"])
            internal.append(s.get("internal_ms", s["wall_ms"]))
            cpu.append(s.get("cpu_ms"))
            iters.append(s["iterations"])
            viol.append(s["bound_violation"])
            status = Status(s["status"])
            if status.failed or s["cost"] is None or s["bound_violation"] > 1e-6:
                failures += 1  # no usable plan
            elif status.capped:
                capped += 1  # stopped by its iteration or time cap: the best iterate, usable
                at_cap += status is Status.MAX_ITERATIONS
            if d["wall_ms"] > 0:
                ratios.append(s["wall_ms"] / d["wall_ms"])
            if s["cost"] is not None and d["cost"] is not None:
                gap, tol = d["cost"] - s["cost"], 0.01 * abs(s["cost"])
                within.append(gap <= tol)
                within_abs.append(gap <= tol + ABS_SLACK)
                within_tight.append(gap <= tol + TIGHT_SLACK)
                if abs(s["cost"]) >= ABS_SLACK:
                    within_big.append(gap <= tol)
        st, it, ist, cst = _stats(times), _stats(iters), _stats(internal), _stats(cpu)

        def mean(x):
            return float(np.mean(x)) if x else None

        summary[name] = {
            "steps": len(times),
            "median_ms": st["median"], "p95_ms": st["p95"], "p99_ms": st["p99"], "max_ms": st["max"],
            "internal_median_ms": ist["median"], "internal_p95_ms": ist["p95"],
            # process CPU time of the solver's own call: on a shared machine the wall-clock
            # tails include time the process waited for a core; CPU time does not
            "cpu_median_ms": cst["median"], "cpu_p95_ms": cst["p95"],
            "failures": failures,
            "capped": capped,  # stopped by a cap (iterations or the clock)
            "iteration_capped": at_cap,
            "median_iterations": it["median"], "p95_iterations": it["p95"],
            "p99_iterations": it["p99"], "max_iterations": it["max"],
            "max_bound_violation": float(max(viol)) if viol else None,
            "median_ratio_to_panoc": float(np.median(ratios)) if ratios else None,
            # the same lead read three more ways: the ratio of the two medians, and the tail
            # of the per-step ratios (p95, p99: the steps where this solver is the slowest
            # against PANOC)
            "ratio_of_medians_to_panoc": (st["median"] / d_median) if st["median"] is not None
            and d_median else None,
            "p95_ratio_to_panoc": float(np.percentile(ratios, 95)) if ratios else None,
            "p99_ratio_to_panoc": float(np.percentile(ratios, 99)) if ratios else None,
            # the 1 % test on steps whose baseline cost is >= 1e-3 (below that, both solvers sit
            # at their own tolerances: transit steps cost ~1e-8): the figure that means something
            "cost_within_1pct_where_cost_ge_1e-3": mean(within_big),
            "steps_cost_ge_1e-3": len(within_big),
            "cost_within_1pct_or_1e-6": mean(within_tight),
            "cost_within_1pct": mean(within),
            "cost_within_1pct_or_1e-3": mean(within_abs),
        }
    return summary


def cost_gaps(records: list[dict], name: str, min_cost: float = 0.0) -> np.ndarray:
    """Relative gaps (J_panoc - J_other) / max(|J_other|, 1e-9), step by step, on the steps whose
    baseline cost is at least ``min_cost``."""
    out = []
    for rec in records:
        s, d = rec["solvers"].get(name), rec["solvers"].get(DRIVER)
        if s and d and s["cost"] is not None and d["cost"] is not None and abs(s["cost"]) >= min_cost:
            out.append((d["cost"] - s["cost"]) / max(abs(s["cost"]), 1e-9))
    return np.asarray(out)


def _markdown(prov: dict, summary: dict, closed: dict, names: list[str], records,
              per_scenario: dict | None = None) -> str:
    def f(x, fmt="{:.3f}"):
        return "—" if x is None else fmt.format(x)

    lines = ["# autoberth bench", "",
             f"Build `{prov['build_profile']}` (`{prov.get('rustflags') or 'no RUSTFLAGS'}`), "
             f"sizes {prov['sizes']}, PANOC {prov['panoc_settings']}, "
             f"casadi {prov['casadi']}, optimization_engine {prov['optimization_engine']}, CPU {prov['cpu']} "
             f"({prov['cores']} cores), OPENBLAS_NUM_THREADS={prov['OPENBLAS_NUM_THREADS']}, {prov['date']}.", "",
             "Paired: every solver gets PANOC's parameters and warm start of every step, one solver "
             "per pass over the kept steps (PANOC timed inside its closed loop); costs are the "
             "one CasADi cost function evaluated at each solver's plan. Times are the whole call from "
             "Python; the solver's own clock is beside it. `*-full`: the full layout, every slot "
             "evaluated; the other baselines are sized to the slots switched on.", "",
             "PANOC's lead is given four ways: the median of the per-step time ratios (solver / "
             "PANOC, same step), the ratio of the two medians, and the p95 and p99 of the per-step "
             "ratios. Every problem size a sized baseline meets is built (and compiled) before "
             "its timed pass.", "",
             "| solver | steps | median ms | p95 ms | p99 ms | max ms | internal median ms | "
             "CPU median / p95 ms | "
             "PANOC's lead (median of per-step ratios) | ratio of medians | per-step ratio p95 | "
             "per-step ratio p99 | cost within 1 % where cost ≥ 1e-3 | "
             "within 1 % or 1e-6, all steps | failures | capped | max bound violation |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n in names:
        s = summary[n]
        lead = "—" if n == DRIVER else f(s["median_ratio_to_panoc"], "{:.1f}×")
        tail = " | ".join("—" if n == DRIVER else f(s[k], "{:.1f}×") for k in (
            "ratio_of_medians_to_panoc", "p95_ratio_to_panoc", "p99_ratio_to_panoc"))
        lines.append(
            f"| {n} | {s['steps']} | {f(s['median_ms'])} | {f(s['p95_ms'])} | {f(s['p99_ms'])} | "
            f"{f(s['max_ms'])} | {f(s['internal_median_ms'])} | {f(s['cpu_median_ms'])} / "
            f"{f(s['cpu_p95_ms'])} | {lead} | {tail} | "
            f"{'—' if n == DRIVER else f(s['cost_within_1pct_where_cost_ge_1e-3'], '{:.2%}')} "
            f"({s['steps_cost_ge_1e-3']}) | {'—' if n == DRIVER else f(s['cost_within_1pct_or_1e-6'], '{:.2%}')} | "
            f"{s['failures']} | {s['capped']} | {f(s['max_bound_violation'], '{:.1e}')} |")
    jit = prov.get("baseline_jit", {})
    if jit:
        lines += ["", "## Compiled baselines (C generated, compiled with gcc once per size, cached)", "",
                  "| solver | sizes | compiled | from the cache | compile s (total) | generate + load s (median) |",
                  "|---|---|---|---|---|---|"]
        for n, per in jit.items():
            infos = list(per.values())
            built = [i for i in infos if not i["cached"]]
            lines.append(f"| {n} | {len({t.split('/', 1)[1] for t in per})} | {len(built)} | "
                         f"{len(infos) - len(built)} | {sum(i['compile_s'] for i in built):.1f} | "
                         f"{np.median([i['generate_s'] + i['load_s'] for i in infos]):.2f} |")
    d = summary[DRIVER]
    lines += ["", "## PANOC's iterations (no clock: tolerance or iteration cap)", "",
              "| median | p95 | p99 | max | steps at the iteration cap |", "|---|---|---|---|---|",
              f"| {f(d['median_iterations'], '{:.0f}')} | {f(d['p95_iterations'], '{:.0f}')} | "
              f"{f(d['p99_iterations'], '{:.0f}')} | {f(d['max_iterations'], '{:.0f}')} | "
              f"{d['iteration_capped']} of {d['steps']} ({d['iteration_capped'] / max(d['steps'], 1):.1%}) |"]
    rt = [n for n in names if n.startswith("panoc-rt")]
    if rt:
        lines += ["", "## The real-time cap (wall clock, timing-dependent)", "",
                  "| cap | steps where it binds | cost within 1 % of uncapped PANOC where cost ≥ 1e-3 | "
                  "cost gap to uncapped PANOC, p95 / max |", "|---|---|---|---|"]
        for n in rt:
            g = -cost_gaps(records, n)  # (J_capped - J_panoc) / |J_panoc|, positive = worse
            bind = sum(r["solvers"][n]["status"] == Status.MAX_DURATION for r in records if n in r["solvers"])
            big = [r for r in records if n in r["solvers"] and r["solvers"][DRIVER]["cost"] is not None
                   and abs(r["solvers"][DRIVER]["cost"]) >= ABS_SLACK and r["solvers"][n]["cost"] is not None]
            ok = [r["solvers"][n]["cost"] - r["solvers"][DRIVER]["cost"] <= 0.01 * abs(r["solvers"][DRIVER]["cost"])
                  for r in big]
            lines.append(f"| {n.removeprefix('panoc-rt')} ms | {bind} of {len(records)} "
                         f"({bind / max(len(records), 1):.1%}) | {np.mean(ok):.2%} ({len(ok)}) | "
                         f"{np.percentile(g, 95):.1e} / {np.max(g):.1e} |")
    lines += ["", "## Cost gaps, (J_panoc − J_baseline) / |J_baseline|, on the steps whose cost is ≥ 1e-3", "",
              "(Negative: PANOC's plan is better. Below 1e-3 both solvers sit at their own tolerances "
              "and relative gaps mean nothing.)", "",
              "| baseline | p5 | median | p95 | p99 | max |", "|---|---|---|---|---|---|"]
    for n in names:
        if n == DRIVER or n.startswith("panoc-rt"):
            continue
        g = cost_gaps(records, n, ABS_SLACK)
        if g.size:
            lines.append(f"| {n} | {np.percentile(g, 5):.2e} | {np.median(g):.2e} | "
                         f"{np.percentile(g, 95):.2e} | {np.percentile(g, 99):.2e} | {np.max(g):.2e} |")
    if per_scenario and len(per_scenario) > 1:
        lines += ["", "## Median ms per scenario (PANOC's lead, median of per-step ratios)", "",
                  "| scenario | steps | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
        for sc, summ in per_scenario.items():
            cells = [f(summ[n]["median_ms"]) + ("" if n == DRIVER or summ[n]["median_ratio_to_panoc"] is None
                                                else f" ({summ[n]['median_ratio_to_panoc']:.1f}×)")
                     for n in names]
            lines.append(f"| {sc} | {summ[DRIVER]['steps']} | " + " | ".join(cells) + " |")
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
              closed_loop: bool = True, realtime: bool = True) -> int:
    from rich.console import Console
    from rich.progress import Progress

    from ..solvers.panoc import extension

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
    if realtime:
        names += [realtime_name(cap) for cap in REALTIME_CAPS_MS]
    form = Formulation(sizes)
    out.mkdir(parents=True, exist_ok=True)
    records: list[dict] = []
    closed: dict = {}
    with Progress(console=console, transient=True) as bar:
        builds: dict = {}
        jits: dict = {}
        for sc in scenarios:
            solvers = {n: _solver(n, sizes) for n in names}
            steps = int(np.ceil(sc.goal.time_limit / sizes.dt))
            task = bar.add_task(f"paired {sc.name}", total=steps * len(names))
            recs, metrics = paired_run(sc, solvers, form, progress=lambda task=task: bar.advance(task))
            bar.update(task, completed=steps)
            # NLP construction time per size (each scenario builds its own, on first use during
            # the run: read after it)
            for n, sv in solvers.items():
                for tag, sec in getattr(sv, "build_s", {}).items():
                    builds.setdefault(n, {})[f"{sc.name}/{tag}"] = sec
                for tag, info in getattr(sv, "jit_s", {}).items():  # compiled baselines
                    jits.setdefault(n, {})[f"{sc.name}/{tag}"] = {
                        k: round(v, 3) if isinstance(v, float) else v for k, v in info.items()}
            records += recs
            closed[(sc.name, DRIVER)] = metrics
            if closed_loop:  # the best-configured baselines only
                for n in [n for n in names[1:] if not n.endswith("-full") and not n.startswith("panoc-rt")]:
                    task = bar.add_task(f"closed loop {sc.name} / {n}", total=sc.goal.time_limit)

                    def show(t: float, total: float, task=task) -> None:
                        bar.update(task, completed=t)

                    run = simulate(sc, solver=n, config=MpcConfig(sizes=sizes), progress=show)
                    closed[(sc.name, n)] = compute_metrics(run)
                    bar.update(task, completed=sc.goal.time_limit)
    summary = summarize(records, names)
    prov["baseline_builds_s"] = {n: {tag: round(sec, 2) for tag, sec in times.items()}
                                 for n, times in builds.items()}
    if jits:  # per size: the library file, compiled or cached, generate / compile / load seconds
        prov["baseline_jit"] = jits
    per_scenario = {sc.name: summarize([r for r in records if r["scenario"] == sc.name], names)
                    for sc in scenarios}
    doc = {"provenance": prov, "summary": summary, "per_scenario": per_scenario,
           "closed_loop": [{"scenario": s, "solver": n, **m} for (s, n), m in closed.items()],
           "steps": records}
    (out / "bench.json").write_text(json.dumps(doc, indent=1, allow_nan=False))
    md = _markdown(prov, summary, closed, names, records, per_scenario)
    (out / "bench.md").write_text(md)
    _plots(records, names, out)
    print(md)
    return 0
