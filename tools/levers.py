"""What each run-time lever does to PANOC, on the problems of real closed loops.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/levers.py scenarios/*.toml --out levers-out

Drives each scenario's closed loop with PANOC at its defaults and keeps every step's problem
(parameters and warm start). Every lever is then solved on all of them, PANOC alone, one lever
per pass; the best plan of two compiled baselines (``ipopt-ms-jit``, ``fatrop-jit``, solved
once) is the reference for cost quality. Per lever: iterations and whole-call times (median /
p95 / p99), steps at the iteration cap, and the share of the steps costing >= 1e-3 whose cost
is within 1 % of the reference. Writes ``levers.json`` and prints a markdown table.

The problems and the reference costs are kept in ``--out`` (``problems.npz``) and reused when
the scenarios and the compiled solver are the same; ``--fresh`` records them again.

Replayed problems overstate what a looser stop keeps: each was warm-started from a loop run at
the defaults. ``--closed-loop`` drives every scenario's loop with each lever instead (settings
levers only), judges each lever's own steps against the same reference solved on them, and
times PANOC's calls inside the loop (``closed-loop.json``):

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/levers.py scenarios/*.toml --closed-loop \
        --levers defaults,"fixed tolerance 1e-6" --out levers-out
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

import autoberth
from autoberth.bench import _Timed  # a solver timed as a whole call from Python
from autoberth.ocp import Formulation
from autoberth.solvers import make_solver
from autoberth.solvers.panoc import PanocSettings, PanocSolver, extension

REFERENCE = ("ipopt-ms-jit", "fatrop-jit")


def _extrapolated(warm: np.ndarray) -> np.ndarray:
    """The shifted plan with its repeated last control replaced by a linear extrapolation."""
    w = np.array(warm, float)
    w[-1] = 2.0 * w[-2] - w[-3]
    return w


#: a fixed stopping bound gamma ||fpr|| < t (OpEn's own rule; 1e-6 was the default before the
#: gradient tolerance)
def _fixed(t: float) -> dict:
    return {"gradient_tolerance": None, "tolerance": t}


#: lever name -> (settings overrides, warm-start transform or None)
LEVERS = {
    "defaults": ({}, None),
    "fixed tolerance 1e-6": (_fixed(1e-6), None),
    "fixed tolerance 2e-6": (_fixed(2e-6), None),
    "fixed tolerance 5e-6": (_fixed(5e-6), None),
    "fixed tolerance 1e-5": (_fixed(1e-5), None),
    "fixed tolerance 5e-7": (_fixed(5e-7), None),
    "gradient tolerance 1e-3": ({"gradient_tolerance": 1e-3}, None),
    "gradient tolerance 1e-2": ({"gradient_tolerance": 1e-2}, None),
    "gradient tolerance floor 1e-6": ({"tolerance": 1e-6}, None),
    "L-BFGS memory 5": ({"lbfgs_memory": 5}, None),
    "L-BFGS memory 10": ({"lbfgs_memory": 10}, None),
    "L-BFGS memory 40": ({"lbfgs_memory": 40}, None),
    "warm start extrapolated": ({}, _extrapolated),
}


def _key(paths) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(Path(p).read_bytes())
    ext = Path(extension().__file__)
    h.update(ext.read_bytes())
    return h.hexdigest()[:16]


def _reference(P, W) -> np.ndarray:
    """The better judged cost of the two compiled baselines on each problem."""
    judge = Formulation().cost_function
    refs = []
    for name in REFERENCE:
        solver = make_solver(name)
        c = []
        for p, w in zip(P, W):
            o = solver.solve(p, w)
            c.append(float(judge(np.asarray(o.nu).ravel(), p)) if np.all(np.isfinite(o.nu)) else np.inf)
        refs.append(c)
    return np.min(np.array(refs), axis=0)


def record(paths, out: Path, fresh: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    cache = out / "problems.npz"
    key = _key(paths)
    if cache.exists() and not fresh:
        d = np.load(cache)
        if str(d["key"]) == key:
            print(f"problems: {len(d['p'])} from {cache}", file=sys.stderr)
            return d["p"], d["w"], d["ref"]
    params: list[np.ndarray] = []
    warms: list[np.ndarray] = []
    for path in paths:
        def on_step(k, eta, res):
            params.append(np.array(res.params, float))
            warms.append(np.array(res.warm, float))
        run = autoberth.simulate(path, on_step=on_step)
        print(f"recorded {path}: {run.reason}, {len(params)} problems so far", file=sys.stderr, flush=True)
    P, W = np.array(params), np.array(warms)
    ref = _reference(P, W)
    out.mkdir(parents=True, exist_ok=True)
    np.savez(cache, p=P, w=W, ref=ref, key=key)
    return P, W, ref


def _figures(its, ms, plans, P, ref, cap: int) -> dict:
    """Iterations and times (median / p95 / p99), steps at the cap, and cost quality against
    ``ref``, the plans judged after the timed pass so that the judge never sits between solves."""
    judge = Formulation().cost_function
    cost = np.array([float(judge(np.asarray(nu).ravel(), p)) for nu, p in zip(plans, P)])
    its, ms = np.asarray(its), np.asarray(ms)
    big = np.abs(ref) >= 1e-3
    ok = cost - ref <= 0.01 * np.abs(ref)
    tight = cost - ref <= 0.01 * np.abs(ref) + 1e-6
    q = lambda x: [float(np.median(x)), float(np.percentile(x, 95)), float(np.percentile(x, 99))]  # noqa: E731
    return {"steps": len(P), "iterations": q(its), "ms": q(ms), "at_cap": int(np.sum(its >= cap)),
            "within_1pct_where_cost_ge_1e-3": float(np.mean(ok[big])), "steps_cost_ge_1e-3": int(big.sum()),
            "outside_1pct": int(np.sum(big & ~ok)), "within_1pct_or_1e-6": float(np.mean(tight))}


def measure(P, W, ref, overrides: dict, transform) -> dict:
    solver = _Timed(PanocSolver(settings=PanocSettings(**overrides)))
    its, ms, plans = [], [], []
    for p, w in zip(P, W):
        o = solver.solve(p, transform(w) if transform else w)
        ms.append(solver.last_call_ms)
        its.append(o.iterations)
        plans.append(o.nu)
    return _figures(its, ms, plans, P, ref, solver.settings.max_iterations)


def closed_loop(paths, overrides: dict) -> dict:
    """Every scenario's loop driven by PANOC with ``overrides``; its own steps judged against the
    reference solved on them, PANOC's calls timed inside the loop."""
    solver = _Timed(PanocSolver(settings=PanocSettings(**overrides)))
    P, W, its, ms, plans, runs = [], [], [], [], [], {}

    def on_step(k, eta, res):
        P.append(np.array(res.params, float))
        W.append(np.array(res.warm, float))
        its.append(res.outcome.iterations)
        ms.append(solver.last_call_ms)
        plans.append(np.asarray(res.outcome.nu, float))

    for path in paths:
        run = autoberth.simulate(path, solver=solver, on_step=on_step)
        runs[str(path)] = {"reason": run.reason, "t_end": float(run.t[-1])}
        print(f"  {path}: {run.reason} at {run.t[-1]:.2f} s", file=sys.stderr, flush=True)
    out = _figures(its, ms, plans, P, _reference(P, W), solver.settings.max_iterations)
    return {**out, "runs": runs}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="+")
    ap.add_argument("--out", type=Path, default=Path("levers-out"))
    ap.add_argument("--fresh", action="store_true", help="record the problems again")
    ap.add_argument("--levers", default=",".join(LEVERS), help="comma-separated (default: all)")
    ap.add_argument("--closed-loop", action="store_true",
                    help="drive each lever's own loops instead of replaying the defaults' problems")
    a = ap.parse_args(argv)
    names = [n.strip() for n in a.levers.split(",")]
    unknown = [n for n in names if n not in LEVERS]
    if unknown:
        print(f"unknown lever(s) {', '.join(map(repr, unknown))}; choose from {', '.join(LEVERS)}", file=sys.stderr)
        return 2
    if a.closed_loop:
        return _main_closed_loop(a, names)
    P, W, ref = record(a.scenarios, a.out, a.fresh)
    rows = {}
    print(f"| lever ({len(P)} problems) | iterations median / p95 / p99 | ms median / p95 / p99 | at the cap | "
          f"within 1 % where cost ≥ 1e-3 | within 1 % or 1e-6 |\n|---|---|---|---|---|---|")
    for n in names:
        r = rows[n] = measure(P, W, ref, *LEVERS[n])
        it, ms = r["iterations"], r["ms"]
        print(f"| {n} | {it[0]:.0f} / {it[1]:.0f} / {it[2]:.0f} | {ms[0]:.3f} / {ms[1]:.3f} / {ms[2]:.3f} | "
              f"{r['at_cap']} | {r['within_1pct_where_cost_ge_1e-3']:.2%} ({r['steps_cost_ge_1e-3']}) | "
              f"{r['within_1pct_or_1e-6']:.2%} |", flush=True)
    (a.out / "levers.json").write_text(json.dumps({"problems": len(P), "scenarios": a.scenarios,
                                                   "reference": REFERENCE, "levers": rows}, indent=1))
    return 0


def _main_closed_loop(a, names) -> int:
    replay_only = [n for n in names if LEVERS[n][1] is not None]
    if replay_only:
        print(f"{', '.join(map(repr, replay_only))}: a warm-start lever, replay only", file=sys.stderr)
        return 2
    rows = {}
    print("| lever (closed loop) | steps | iterations median / p95 / p99 | ms median / p95 / p99 | at the cap | "
          "within 1 % where cost ≥ 1e-3 |\n|---|---|---|---|---|---|")
    for n in names:
        print(f"{n}:", file=sys.stderr, flush=True)
        r = rows[n] = closed_loop(a.scenarios, LEVERS[n][0])
        it, ms = r["iterations"], r["ms"]
        print(f"| {n} | {r['steps']} | {it[0]:.0f} / {it[1]:.0f} / {it[2]:.0f} | {ms[0]:.3f} / {ms[1]:.3f} / "
              f"{ms[2]:.3f} | {r['at_cap']} | {r['within_1pct_where_cost_ge_1e-3']:.2%} ({r['outside_1pct']} of "
              f"{r['steps_cost_ge_1e-3']} outside) |", flush=True)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "closed-loop.json").write_text(json.dumps({"scenarios": a.scenarios, "reference": REFERENCE,
                                                        "levers": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
