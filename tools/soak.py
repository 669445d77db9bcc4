"""Long soak and solver fuzz of the whole pipeline ("nothing breaks").

Command (from the repository root; takes several minutes on the 2-core machine)::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/soak.py

or, the same run through pytest (the ``slow`` marker, deselected by default)::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python -m pytest -m slow tests/test_soak.py -s

Options: ``--fuzz-calls`` (default 100000), ``--solves`` (100000), ``--dockings`` (100),
``--seed``; e.g. ``tools/soak.py --fuzz-calls 2000 --solves 2000 --dockings 5`` for a quick look.

What it does, in one process:

1. **Solver fuzz**: ``--fuzz-calls`` calls of the compiled extension ``autoberth._solver``
   (``solve``, ``solve_plan``, ``cost``, ``gradient``; both backends) and of ``PanocSolver.solve`` with random
   parameter vectors and warm starts: realistic vectors recorded from a docking and perturbed,
   Gaussian, uniform over +-1e6, huge (up to 1e308), tiny, all zeros, NaN, +-inf, and arrays of the
   wrong dtype, length, dimension or stride. Every call must return a sane result (status one of
   the documented ones, z finite in [0, 1], cost finite or NaN as the status says, iteration count
   within the cap, a finite non-negative time) or raise ``ValueError``/``TypeError`` exactly when
   the input is unusable. Anything else is counted as a crash. Each solve's wall time and its
   thread's CPU time are measured; the maxima are reported against the time cap, and a solve
   that computed past ``CAP_MS + CAP_SLACK_MS`` fails the run.
2. **Soak**: after a warm-up (one docking of each shipped scenario, 1000 solves), 100 rounds of
   ``--solves / 100`` PANOC solves of recorded docking problems plus ``--dockings / 100`` full
   dockings (``sim.run`` + ``compute_metrics`` + a strict JSON dump), cycling through the shipped
   scenarios. RSS (``VmRSS``) and the peak (``VmHWM``, reset through ``/proc/self/clear_refs``
   after the warm-up and after every window of 10 rounds) are sampled; the peak of the last
   window must not exceed the peak of the first window by more than ``RSS_SLACK_KB``.

Exit status 0 when nothing broke, 1 otherwise; the figures are printed either way.
"""
from __future__ import annotations

import argparse
import gc
import json
import math
import re
import time
from collections import Counter, defaultdict
from pathlib import Path

import autoberth  # noqa: F401  (first: it sets OPENBLAS_NUM_THREADS before numpy loads)

# isort: split
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
SHIPPED = ("small", "narrow-passage", "sharp-turn", "reverse-berth", "krossholmen")

from autoberth.solvers import Status  # noqa: E402

#: what PANOC may report (the baselines' INFEASIBLE and ERROR it never does)
STATUSES = frozenset(s.value for s in Status) - {Status.INFEASIBLE.value, Status.ERROR.value}
CAP_MS = 4.5  # PanocSolver's default time cap
MAX_ITERATIONS = 1000  # PanocSolver's default iteration cap
# The cap is checked between PANOC iterations, so a call may overrun it by one iteration (a line
# search of up to 10 and a Lipschitz backtrack of up to 10 cost and gradient evaluations) plus
# scheduling noise on a shared machine. A call whose own thread computed for longer than
# CAP_MS + CAP_SLACK_MS "ran past its cap"; a wall time past it is reported as well.
CAP_SLACK_MS = 10.0
# kB: allocator noise allowed between the first and the last window's peak RSS.
RSS_SLACK_KB = 8 * 1024


# ---------------------------------------------------------------------------------------------
# Memory


def memory_kb() -> dict[str, int]:
    """VmRSS (current) and VmHWM (peak since start or the last reset) of this process, in kB."""
    text = Path("/proc/self/status").read_text()
    out = {}
    for k in ("VmRSS", "VmHWM"):
        m = re.search(rf"^{k}:\s+(\d+)", text, re.M)
        if m is None:
            raise RuntimeError(f"/proc/self/status has no {k}")
        out[k] = int(m.group(1))
    return out


def reset_peak() -> bool:
    """Reset VmHWM to the current RSS (Linux >= 4.0); False where that is not possible."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


# ---------------------------------------------------------------------------------------------
# Recorded problems


def load(name: str):
    from autoberth.scenario import load_scenario

    return load_scenario(SCENARIOS / f"{name}.toml")


def recorded_problems(name: str = "small") -> list[tuple[np.ndarray, np.ndarray]]:
    """(p, warm start) of every MPC step of one PANOC docking of a shipped scenario."""
    from autoberth.api import simulate

    rec: list[tuple[np.ndarray, np.ndarray]] = []
    simulate(load(name), solver="panoc", on_step=lambda k, eta, res: rec.append((res.params.copy(),
                                                                          res.warm.copy())))
    return rec


# ---------------------------------------------------------------------------------------------
# Solver fuzz

KINDS = ("realistic", "perturbed", "gaussian", "uniform", "huge", "tiny", "zeros", "nan", "inf",
         "bad_array", "python_layer")


def _random_params(rng: np.random.Generator, kind: str, base: list, n_p: int) -> np.ndarray:
    if kind in ("realistic", "perturbed", "python_layer"):
        p = base[int(rng.integers(len(base)))][0].copy()
        if kind == "perturbed":
            idx = rng.integers(0, n_p, int(rng.integers(1, 8)))
            p[idx] = rng.choice([0.0, -1.0, 1e-300, 1e3, -1e6, 1e12, 1e300, -1e300], idx.size)
        return p
    if kind == "gaussian":
        return rng.normal(0.0, 10.0, n_p)
    if kind == "uniform":
        return rng.uniform(-1e6, 1e6, n_p)
    if kind == "huge":
        return rng.choice([-1.0, 1.0], n_p) * 10.0 ** rng.uniform(0, 308, n_p)
    if kind == "tiny":
        return rng.choice([-1.0, 1.0], n_p) * 10.0 ** rng.uniform(-308, 0, n_p)
    if kind == "zeros":
        return np.zeros(n_p)
    if kind in ("nan", "inf"):
        p = base[int(rng.integers(len(base)))][0].copy()
        idx = rng.integers(0, n_p, int(rng.integers(1, 4)))
        p[idx] = np.nan if kind == "nan" else rng.choice([np.inf, -np.inf], idx.size)
        return p
    raise ValueError(kind)


def _random_z(rng: np.random.Generator, kind: str, n_z: int) -> np.ndarray:
    r = rng.random()
    if kind == "zeros" or r < 0.1:
        return np.zeros(n_z)
    if r < 0.2:
        return rng.uniform(-1e6, 1e6, n_z)  # far outside the box: clipped by the extension
    return rng.uniform(-0.5, 1.5, n_z)


_BAD_ARRAYS = (
    ("int64", lambda a: a.astype(np.int64)),
    ("float32", lambda a: a.astype(np.float32)),
    ("2-D", lambda a: a.reshape(1, -1)),
    ("short", lambda a: a[:-1].copy()),
    ("long", lambda a: np.r_[a, 0.0]),
    ("empty", lambda a: np.zeros(0)),
    ("strided", lambda a: np.repeat(a, 2)[::2]),
    ("list", lambda a: a.tolist()),
    ("object", lambda a: a.astype(object)),
    ("0-D", lambda a: np.float64(a[0])),
)


class FuzzStats:
    """Counts of one fuzz run; ``crashes`` lists (kind, what happened) of every broken call."""

    def __init__(self) -> None:
        self.calls: Counter[str] = Counter()
        self.outcomes: Counter[str] = Counter()
        self.crashes: list[tuple[str, str]] = []
        self.max_wall_ms = 0.0
        self.max_internal_ms = 0.0
        self.over_cap = 0  # solves longer than CAP_MS + CAP_SLACK_MS
        self.solve_calls = 0
        self.slowest = ""  # the longest solve: kind, backend, status, iterations
        self.max_internal_by: defaultdict[str, float] = defaultdict(float)  # backend -> max internal ms
        self.max_cpu_ms = 0.0  # thread CPU time of the longest-computing solve
        self.descheduled = 0  # wall past cap + slack while the CPU time was within it
        self.walls: list[float] = []

    def time(self, kind: str, backend: str, wall: float, internal: float, status: str,
             iterations: int, cpu: float) -> None:
        self.solve_calls += 1
        self.walls.append(wall)
        if wall > self.max_wall_ms:
            self.slowest = (f"{kind} on {backend}: {status} after {iterations} iterations, "
                            f"{wall:.2f} ms wall, {internal:.2f} ms inside, {cpu:.2f} ms CPU")
        self.max_wall_ms = max(self.max_wall_ms, wall)
        self.max_cpu_ms = max(self.max_cpu_ms, cpu)
        self.max_internal_ms = max(self.max_internal_ms, internal)
        self.max_internal_by[backend] = max(self.max_internal_by[backend], internal)
        # "ran past its cap": the solve itself computed past cap + slack (its thread's CPU
        # time). A wall time past it with the CPU time within it is the OS running another
        # process meanwhile (the machine is shared), counted apart.
        if cpu > CAP_MS + CAP_SLACK_MS:
            self.over_cap += 1
        elif wall > CAP_MS + CAP_SLACK_MS:
            self.descheduled += 1

    @property
    def total(self) -> int:
        return sum(self.calls.values())

    def summary(self) -> dict:
        return {"calls": self.total, "per_kind": dict(self.calls), "outcomes": dict(self.outcomes),
                "crashes": len(self.crashes), "solve_calls": self.solve_calls,
                "max_wall_ms": round(self.max_wall_ms, 3),
                "max_internal_ms": round(self.max_internal_ms, 3), "cap_ms": CAP_MS,
                "max_internal_ms_by_backend": {k: round(v, 3) for k, v in self.max_internal_by.items()},
                "max_cpu_ms": round(self.max_cpu_ms, 3),
                "wall_ms_p99": round(float(np.percentile(self.walls, 99)), 3) if self.walls else None,
                "wall_ms_p999": round(float(np.percentile(self.walls, 99.9)), 3) if self.walls else None,
                "over_cap_wall_1ms": int(np.sum(np.asarray(self.walls) > CAP_MS + 1.0)),
                "slowest": self.slowest, "over_cap_plus_slack": self.over_cap,
                "descheduled": self.descheduled}


def _check_result(r, n_z: int) -> str | None:
    """Why a SolveResult is not sane, or None."""
    from autoberth import _solver as ext

    if not isinstance(r, ext.SolveResult):
        return f"returned {type(r).__name__}"
    if r.status not in STATUSES:
        return f"unknown status {r.status!r}"
    z = r.z
    if not (isinstance(z, np.ndarray) and z.dtype == np.float64 and z.shape == (n_z,)):
        return f"z is {type(z).__name__} {getattr(z, 'shape', None)}"
    if not (np.all(np.isfinite(z)) and np.all(z >= 0.0) and np.all(z <= 1.0)):
        return "z is not finite in [0, 1]"
    if not isinstance(r.iterations, int) or not 0 <= r.iterations <= MAX_ITERATIONS:
        return f"iterations {r.iterations!r}"
    if not (isinstance(r.solve_time_ms, float) and math.isfinite(r.solve_time_ms)
            and r.solve_time_ms >= 0):
        return f"solve_time_ms {r.solve_time_ms!r}"
    finite_cost = math.isfinite(r.cost)
    if r.status in ("not_finite", "cost_error"):
        if finite_cost or r.iterations != 0:
            return f"status {r.status} with cost {r.cost} and {r.iterations} iterations"
    elif not finite_cost:
        return f"status {r.status} with cost {r.cost}"
    return None


def fuzz_solver(calls: int, seed: int = 0, base: list | None = None,
                cap_ms: float = CAP_MS) -> FuzzStats:
    """``calls`` fuzzed calls of the compiled solver and PanocSolver (see the module docstring)."""
    from autoberth import _solver as ext
    from autoberth.solvers.base import SolveOutcome
    from autoberth.solvers.panoc import PanocSolver, compiled_solver

    rng = np.random.default_rng(seed)
    n_p, n_z = ext.N_PARAMETERS, ext.N_DECISION
    base = base if base is not None else recorded_problems("small")
    solvers = {
        "native": compiled_solver(tolerance=1e-6, lbfgs_memory=20, max_iterations=MAX_ITERATIONS,
                             max_duration_ms=cap_ms, backend="native"),
        "casadi": compiled_solver(tolerance=1e-6, lbfgs_memory=20, max_iterations=MAX_ITERATIONS,
                             max_duration_ms=cap_ms, backend="casadi"),
    }
    wrapper = PanocSolver(max_duration_ms=cap_ms, max_iterations=MAX_ITERATIONS)
    stats = FuzzStats()
    for i in range(calls):
        kind = KINDS[i % len(KINDS)]
        stats.calls[kind] += 1
        backend = "casadi" if rng.random() < 0.1 else "native"
        s = solvers[backend]
        p = _random_params(rng, "realistic" if kind == "bad_array" else kind, base, n_p)
        z = _random_z(rng, kind, n_z)
        if kind == "python_layer":
            _fuzz_python_layer(rng, wrapper, p, base, stats, SolveOutcome)
            continue
        if kind == "bad_array":
            which = int(rng.integers(2))
            label, bad = _BAD_ARRAYS[int(rng.integers(len(_BAD_ARRAYS)))]
            args = (bad(p), z) if which == 0 else (p, bad(z))
            method = ("solve", "solve_plan", "cost", "gradient")[int(rng.integers(4))]
            try:
                if method in ("solve", "solve_plan"):
                    getattr(s, method)(*args)
                else:
                    getattr(s, method)(args[1], args[0])
            except (TypeError, ValueError):
                stats.outcomes["rejected bad array"] += 1
            except Exception as exc:  # noqa: BLE001 - that is what we count
                stats.crashes.append((kind, f"{method}({label}): {type(exc).__name__}: {exc}"))
            else:
                stats.crashes.append((kind, f"{method}({label}) accepted a bad array"))
            continue
        unusable = not np.all(np.isfinite(p))
        method = "solve" if rng.random() < 0.8 else ("cost", "gradient")[int(rng.integers(2))]
        try:
            t0, c0 = time.perf_counter(), time.thread_time()
            if method == "solve":
                r = s.solve(p, z)
            elif method == "cost":
                r = s.cost(np.clip(z, 0, 1), p)
            else:
                r = s.gradient(np.clip(z, 0, 1), p)
            wall = (time.perf_counter() - t0) * 1000.0
            cpu = (time.thread_time() - c0) * 1000.0
        except ValueError as exc:
            if unusable:
                stats.outcomes["rejected non-finite"] += 1
            else:
                stats.crashes.append((kind, f"{method} rejected a finite input: {exc}"))
            continue
        except Exception as exc:  # noqa: BLE001
            stats.crashes.append((kind, f"{method}: {type(exc).__name__}: {exc}"))
            continue
        if unusable:
            stats.crashes.append((kind, f"{method} accepted a non-finite input"))
            continue
        if method == "solve":
            stats.time(kind, backend, wall, r.solve_time_ms, r.status, r.iterations, cpu)
            why = _check_result(r, n_z)
            if why is not None:
                stats.crashes.append((kind, why))
            else:
                stats.outcomes[r.status] += 1
        elif method == "cost":
            if not isinstance(r, float):
                stats.crashes.append((kind, f"cost returned {type(r).__name__}"))
            else:
                stats.outcomes["cost " + ("finite" if math.isfinite(r) else "nan")] += 1
        else:
            if not (isinstance(r, np.ndarray) and r.shape == (n_z,)):
                stats.crashes.append((kind, "gradient of the wrong shape"))
            else:
                ok = np.all(np.isfinite(r)) or np.all(np.isnan(r))
                stats.outcomes["gradient " + ("finite" if np.all(np.isfinite(r)) else "nan")] += 1
                if not ok:
                    stats.crashes.append((kind, "gradient partly non-finite"))
    return stats


def _fuzz_python_layer(rng, wrapper, p, base, stats: FuzzStats, outcome_type) -> None:
    """PanocSolver.solve: realistic p, warm starts (N, 3) in physical units, broken at random."""
    lay = wrapper.form.layout
    n = wrapper.form.sizes.horizon
    warm = base[int(rng.integers(len(base)))][1].copy()
    broken = None
    r = rng.random()
    if r < 0.15:
        warm[int(rng.integers(n)), int(rng.integers(3))] = np.nan
        broken = "warm nan"
    elif r < 0.25:
        warm = warm[:-1]
        broken = "warm shape"
    elif r < 0.35:
        p = p.copy()
        p[lay["nu_max"]] = p[lay["nu_min"]]
        broken = "empty box"
    elif r < 0.45:
        p = p.copy()
        p[int(rng.integers(p.size))] = np.inf
        broken = "p inf"
    elif r < 0.6:
        warm = warm * 10.0 ** rng.uniform(0, 6)  # far outside the box: clipped
    try:
        t0, c0 = time.perf_counter(), time.thread_time()
        out = wrapper.solve(p, warm)
        wall = (time.perf_counter() - t0) * 1000.0
        cpu = (time.thread_time() - c0) * 1000.0
    except ValueError as exc:
        if broken is None:
            stats.crashes.append(("python_layer", f"rejected a good input: {exc}"))
        else:
            stats.outcomes[f"python rejected {broken}"] += 1
        return
    except Exception as exc:  # noqa: BLE001
        stats.crashes.append(("python_layer", f"{type(exc).__name__}: {exc}"))
        return
    if broken is not None:
        stats.crashes.append(("python_layer", f"accepted {broken}"))
        return
    stats.time("python_layer", "native", wall, out.solve_ms, out.status, out.iterations, cpu)
    lo, hi = p[lay["nu_min"]], p[lay["nu_max"]]
    if not (isinstance(out, outcome_type) and out.nu.shape == (n, 3) and np.all(np.isfinite(out.nu))
            and np.all(out.nu >= lo - 1e-9) and np.all(out.nu <= hi + 1e-9)
            and out.status in STATUSES):
        stats.crashes.append(("python_layer", f"bad outcome {out.status}"))
        return
    stats.outcomes[f"python {out.status}"] += 1


# ---------------------------------------------------------------------------------------------
# Soak


def docking(name: str, solver) -> dict:
    """One full docking: closed loop, metrics, strict JSON (no NaN)."""
    from autoberth.api import simulate
    from autoberth.outputs.metrics import compute_metrics

    run = simulate(load(name), solver=solver)
    m = compute_metrics(run)
    json.dumps(m, allow_nan=False)
    return m


def soak(solves: int, dockings: int, rounds: int = 100, window: int = 10, log=print) -> dict:
    """The soak of the module docstring; returns its figures (RSS in kB)."""
    from autoberth.solvers import make_solver

    rounds = max(1, min(rounds, max(solves, dockings, 1)))
    window = max(1, min(window, rounds))
    solver = make_solver("panoc")
    problems = []
    start = memory_kb()
    t0 = time.perf_counter()
    warm_docked = {}
    for name in SHIPPED:  # warm-up: one docking of each, recording its problems
        from autoberth.api import simulate

        rec: list = []
        run = simulate(load(name), solver=solver,
                      on_step=lambda k, eta, res, rec=rec: rec.append((res.params.copy(), res.warm.copy())))
        warm_docked[name] = bool(run.docked)
        problems.extend(rec)
    for i in range(1000):
        p, w = problems[i % len(problems)]
        solver.solve(p, w)
    gc.collect()
    warm = memory_kb()
    peak_reset = reset_peak()
    log(f"warm-up: {len(SHIPPED)} dockings, 1000 solves in {time.perf_counter() - t0:.0f} s; "
        f"RSS {warm['VmRSS'] / 1024:.1f} MB, peak {warm['VmHWM'] / 1024:.1f} MB")

    statuses: Counter[str] = Counter()
    slowest: list[tuple[float, int, str, int]] = []  # (ms, problem index, status, iterations)
    bad_solves = 0
    docked: Counter[str] = Counter()
    not_docked: list[str] = []
    windows = []
    k_solve = k_dock = 0
    t1 = time.perf_counter()
    for r in range(rounds):
        n_s = solves * (r + 1) // rounds - solves * r // rounds
        for _ in range(n_s):
            i = k_solve % len(problems)
            p, w = problems[i]
            c0 = time.perf_counter()
            out = solver.solve(p, w)
            ms = (time.perf_counter() - c0) * 1000.0
            if len(slowest) < 5 or ms > slowest[-1][0]:
                slowest = sorted(slowest + [(ms, i, str(out.status), int(out.iterations))], reverse=True)[:5]
            statuses[str(out.status)] += 1
            if not (out.finite and out.nu.shape == w.shape):
                bad_solves += 1
            k_solve += 1
        n_d = dockings * (r + 1) // rounds - dockings * r // rounds
        for _ in range(n_d):
            name = SHIPPED[k_dock % len(SHIPPED)]
            m = docking(name, solver)
            if m["docked"] and not m["collision"]:
                docked[name] += 1
            else:
                not_docked.append(f"{name}: {m['reason']}")
            k_dock += 1
        if (r + 1) % window == 0 or r == rounds - 1:
            gc.collect()
            mem = memory_kb()
            windows.append({"round": r + 1, "solves": k_solve, "dockings": k_dock,
                            "rss_kb": mem["VmRSS"], "peak_kb": mem["VmHWM"]})
            log(f"  round {r + 1:3d}: {k_solve} solves, {k_dock} dockings, "
                f"RSS {mem['VmRSS'] / 1024:.1f} MB, window peak {mem['VmHWM'] / 1024:.1f} MB, "
                f"{time.perf_counter() - t1:.0f} s")
            reset_peak()
    end = memory_kb()
    first, last = windows[0], windows[-1]
    growth = last["peak_kb"] - first["peak_kb"]
    return {
        "solves": k_solve, "dockings": k_dock, "statuses": dict(statuses), "bad_solves": bad_solves,
        "docked": dict(docked), "not_docked": not_docked, "warmup_docked": warm_docked,
        "rss_start_kb": start["VmRSS"],
        "rss_after_warmup_kb": warm["VmRSS"], "peak_after_warmup_kb": warm["VmHWM"],
        "slowest_solves": [{"ms": round(ms, 3), "problem": i, "status": st, "iterations": it}
                           for ms, i, st, it in slowest],
        "rss_end_kb": end["VmRSS"], "first_window_peak_kb": first["peak_kb"],
        "last_window_peak_kb": last["peak_kb"], "max_window_peak_kb": max(w["peak_kb"] for w in windows),
        "peak_growth_kb": growth, "peak_reset_supported": peak_reset, "windows": windows,
        "seconds": round(time.perf_counter() - t1, 1),
        "rss_ok": growth <= RSS_SLACK_KB,
    }


# ---------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fuzz-calls", type=int, default=100_000)
    ap.add_argument("--solves", type=int, default=100_000)
    ap.add_argument("--dockings", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=Path("soak-summary.json"),
                    help="the summary of the figures (default: %(default)s)")
    args = ap.parse_args(argv)
    figures: dict = {}
    ok = True
    if args.fuzz_calls > 0:
        t0 = time.perf_counter()
        stats = fuzz_solver(args.fuzz_calls, seed=args.seed)
        figures["fuzz"] = stats.summary()
        figures["fuzz"]["seconds"] = round(time.perf_counter() - t0, 1)
        print(f"solver fuzz: {stats.total} calls in {figures['fuzz']['seconds']} s; "
              f"{len(stats.crashes)} crashes; per kind {dict(stats.calls)}")
        print(f"  outcomes {dict(stats.outcomes)}")
        f = figures["fuzz"]
        print(f"  {stats.solve_calls} solves, cap {CAP_MS} ms: max wall {stats.max_wall_ms:.2f} ms "
              f"(p99 {f['wall_ms_p99']} ms, p99.9 {f['wall_ms_p999']} ms, {f['over_cap_wall_1ms']} "
              f"over cap + 1 ms), max CPU {stats.max_cpu_ms:.2f} ms, max inside the solver "
              f"{stats.max_internal_ms:.2f} ms {dict(stats.max_internal_by)}")
        print(f"  past cap + {CAP_SLACK_MS:g} ms: {stats.over_cap} computing, "
              f"{stats.descheduled} only in wall time (descheduled)")
        print(f"  slowest: {stats.slowest}")
        for kind, what in stats.crashes[:20]:
            print(f"  CRASH [{kind}] {what}")
        ok &= not stats.crashes and stats.over_cap == 0
    if args.solves > 0 or args.dockings > 0:
        s = soak(args.solves, args.dockings)
        figures["soak"] = s
        print(f"soak: {s['solves']} solves and {s['dockings']} dockings in {s['seconds']} s; "
              f"statuses {s['statuses']}; {s['bad_solves']} unusable solves; docked {s['docked']}"
              + (f"; NOT docked {s['not_docked']}" if s["not_docked"] else ""))
        print(f"  RSS at start {s['rss_start_kb'] / 1024:.1f} MB, after warm-up "
              f"{s['rss_after_warmup_kb'] / 1024:.1f} MB, at the end "
              f"{s['rss_end_kb'] / 1024:.1f} MB; peak: first window "
              f"{s['first_window_peak_kb'] / 1024:.1f} MB, last window "
              f"{s['last_window_peak_kb'] / 1024:.1f} MB, growth {s['peak_growth_kb'] / 1024:+.1f} MB "
              f"(allowed {RSS_SLACK_KB / 1024:.0f} MB): {'OK' if s['rss_ok'] else 'GREW'}")
        print(f"  slowest solves: {s['slowest_solves']}")
        ok &= s["rss_ok"] and s["bad_solves"] == 0 and not s["not_docked"]
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    print("soak:", "nothing broke" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
