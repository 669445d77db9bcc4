"""Closed loops driven by several solvers on several scenarios: one CSV row per (scenario, solver).

    python -m autoberth.bench.closed_loops scenarios/*.toml scenarios/*/*.toml \
        --solvers panoc,acados-rti,acados-sqp --out docs/results/closed-loop-acados.csv

Each run is ``api.simulate(scenario, solver=name)`` with the default (kinematic) plant and MPC
settings, no wall-clock cap: the same loop as ``autoberth dock``. The columns are the run's
metrics (``outputs.metrics.compute_metrics``): docked, why it ended, time to dock, final
position and heading error, minimum clearance (hull to static obstacles and vessels), the
solver's median / p95 time per step and its iterations, failures and fallbacks, and the run's
wall time in this process.
"""
from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

COLUMNS = ("scenario", "file", "solver", "docked", "reason", "time_to_dock_s", "final_position_error_m",
           "final_heading_error_deg", "min_clearance_m", "steps", "solve_median_ms", "solve_p95_ms",
           "iterations_median", "solver_failures", "kept_warm_start", "shifted_plan", "controlled_stop",
           "wall_s")


def run(files: list[str], solvers: list[str], log=print) -> list[dict]:
    from ..api import simulate
    from ..outputs.metrics import compute_metrics
    from ..scenario import load_scenario

    rows = []
    for f in files:
        sc = load_scenario(f)
        for name in solvers:
            t0 = time.perf_counter()
            m = compute_metrics(simulate(sc, solver=name))
            wall = time.perf_counter() - t0
            fb = m.get("fallbacks", {})
            row = {"scenario": sc.name, "file": f, "solver": name, "docked": m["docked"],
                   "reason": m["reason"], "time_to_dock_s": m["time_to_dock_s"],
                   "final_position_error_m": m["final_position_error_m"],
                   "final_heading_error_deg": m["final_heading_error_deg"],
                   "min_clearance_m": m["min_clearance_m"], "steps": m["steps"],
                   "solve_median_ms": m["solve_ms"]["median"], "solve_p95_ms": m["solve_ms"]["p95"],
                   "iterations_median": m["solver_iterations"]["median"],
                   "solver_failures": m["solver_failures"],
                   "kept_warm_start": fb.get("kept_warm_start", 0), "shifted_plan": fb.get("shifted_plan", 0),
                   "controlled_stop": fb.get("controlled_stop", 0), "wall_s": round(wall, 2)}
            rows.append(row)
            log(f"{sc.name} / {name}: {'DOCKED' if m['docked'] else 'NOT DOCKED'} ({m['reason']}) "
                f"t={m['time_to_dock_s']} err={m['final_position_error_m']} clear={m['min_clearance_m']} "
                f"median {m['solve_ms']['median']} ms, {wall:.1f} s")
    return rows


def write_csv(rows: list[dict], out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.7g}" if isinstance(v, float) else v) for k, v in r.items()})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="+")
    ap.add_argument("--solvers", default="panoc,acados-rti,acados-sqp")
    ap.add_argument("--out", default="closed-loops.csv")
    args = ap.parse_args(argv)
    rows = run(args.scenarios, [s.strip() for s in args.solvers.split(",") if s.strip()],
               log=lambda msg: print(msg, file=sys.stderr, flush=True))
    write_csv(rows, Path(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
