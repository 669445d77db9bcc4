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
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

import autoberth
from autoberth.ocp import Formulation
from autoberth.solvers import make_solver
from autoberth.solvers.panoc import PanocSettings, PanocSolver, extension

REFERENCE = ("ipopt-ms-jit", "fatrop-jit")


def _extrapolated(warm: np.ndarray) -> np.ndarray:
    """The shifted plan with its repeated last control replaced by a linear extrapolation."""
    w = np.array(warm, float)
    w[-1] = 2.0 * w[-2] - w[-3]
    return w


#: lever name -> (settings overrides, warm-start transform or None)
LEVERS = {
    "defaults": ({}, None),
    "tolerance 2e-6": ({"tolerance": 2e-6}, None),
    "tolerance 5e-6": ({"tolerance": 5e-6}, None),
    "tolerance 1e-5": ({"tolerance": 1e-5}, None),
    "tolerance 5e-7": ({"tolerance": 5e-7}, None),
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


def record(paths, out: Path, fresh: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    cache = out / "problems.npz"
    key = _key(paths)
    if cache.exists() and not fresh:
        d = np.load(cache)
        if str(d["key"]) == key:
            print(f"problems: {len(d['p'])} from {cache}", file=sys.stderr)
            return d["p"], d["w"], d["ref"]
    P, W = [], []
    for path in paths:
        def on_step(k, eta, res):
            P.append(np.array(res.params, float))
            W.append(np.array(res.warm, float))
        run = autoberth.simulate(path, on_step=on_step)
        print(f"recorded {path}: {run.reason}, {len(P)} problems so far", file=sys.stderr, flush=True)
    P, W = np.array(P), np.array(W)
    judge = Formulation().cost_function
    refs = []
    for name in REFERENCE:
        solver = make_solver(name)
        c = []
        for p, w in zip(P, W):
            o = solver.solve(p, w)
            c.append(float(judge(np.asarray(o.nu).ravel(), p)) if np.all(np.isfinite(o.nu)) else np.inf)
        refs.append(c)
        print(f"reference {name}: done", file=sys.stderr, flush=True)
    ref = np.min(np.array(refs), axis=0)
    out.mkdir(parents=True, exist_ok=True)
    np.savez(cache, p=P, w=W, ref=ref, key=key)
    return P, W, ref


def measure(P, W, ref, overrides: dict, transform) -> dict:
    solver = PanocSolver(settings=PanocSettings(**overrides))
    judge = Formulation().cost_function
    its, ms, plans = [], [], []
    for p, w in zip(P, W):
        w = transform(w) if transform else w
        t0 = time.perf_counter()
        o = solver.solve(p, w)
        ms.append((time.perf_counter() - t0) * 1e3)
        its.append(o.iterations)
        plans.append(o.nu)
    # judged after the timed pass, so that the judge's work does not sit between the solves
    cost = [float(judge(np.asarray(nu).ravel(), p)) for nu, p in zip(plans, P)]
    its, ms, cost = map(np.asarray, (its, ms, cost))
    big = np.abs(ref) >= 1e-3
    ok = cost - ref <= 0.01 * np.abs(ref)
    tight = cost - ref <= 0.01 * np.abs(ref) + 1e-6
    q = lambda x: [float(np.median(x)), float(np.percentile(x, 95)), float(np.percentile(x, 99))]  # noqa: E731
    return {"iterations": q(its), "ms": q(ms), "at_cap": int(np.sum(its >= solver.settings.max_iterations)),
            "within_1pct_where_cost_ge_1e-3": float(np.mean(ok[big])), "steps_cost_ge_1e-3": int(big.sum()),
            "within_1pct_or_1e-6": float(np.mean(tight))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="+")
    ap.add_argument("--out", type=Path, default=Path("levers-out"))
    ap.add_argument("--fresh", action="store_true", help="record the problems again")
    ap.add_argument("--levers", default=",".join(LEVERS), help="comma-separated (default: all)")
    a = ap.parse_args(argv)
    names = [n.strip() for n in a.levers.split(",")]
    unknown = [n for n in names if n not in LEVERS]
    if unknown:
        print(f"unknown lever(s) {', '.join(map(repr, unknown))}; choose from {', '.join(LEVERS)}", file=sys.stderr)
        return 2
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


if __name__ == "__main__":
    sys.exit(main())
